"""common: the infrastructure every layer shares and no physics: progress bars, provenance, threads.

``progress.progress_bar`` (tqdm or a silent stand-in), ``provenance.versions`` / ``commit`` /
``machine`` (written beside every result), ``threads.numba_threads_for_workers`` (one Numba
thread per worker process). It imports nothing of the project's.
"""
