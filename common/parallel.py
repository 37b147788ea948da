"""One map over tasks, here, in worker processes (joblib) or on a Dask cluster."""

from __future__ import annotations

__all__ = ["map_tasks"]


def map_tasks(fn, tasks, workers: int = 1, scheduler: str | None = None):
    """``(task, fn(task))`` for each of ``tasks`` as it finishes: here, in order (``workers`` <= 1),
    in ``workers`` joblib processes with one Numba thread each (two Numba thread pools on 2 cores
    slow each other badly), or on the Dask cluster at ``scheduler``."""
    tasks = list(tasks)
    if scheduler:
        from dask.distributed import Client, as_completed

        with Client(scheduler) as client:
            futures = {client.submit(fn, task, pure=False): task for task in tasks}
            for future in as_completed(futures):
                yield futures[future], future.result()
    elif workers <= 1:
        for task in tasks:
            yield task, fn(task)
    else:
        from joblib import Parallel, delayed

        from common.threads import numba_threads_for_workers

        with numba_threads_for_workers(1):
            yield from Parallel(n_jobs=workers, return_as="generator_unordered")(
                delayed(lambda task: (task, fn(task)))(task) for task in tasks
            )
