"""common: the infrastructure every layer shares and no physics: progress bars, provenance, threads,
lazy package exports, one parallel map.

``progress.progress_bar`` (tqdm or a silent stand-in), ``provenance.versions`` / ``commit`` /
``machine`` (written beside every result), ``threads.numba_threads_for_workers`` (one Numba
thread per worker process), ``lazy.lazy_exports`` (PEP 562 package exports), ``parallel.map_tasks``
(here, in joblib processes or on a Dask cluster). It imports nothing of the project's.
"""
