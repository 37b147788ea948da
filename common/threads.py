"""Thread settings for worker processes."""

from __future__ import annotations

import os
from contextlib import contextmanager

__all__ = ["numba_threads_for_workers"]


@contextmanager
def numba_threads_for_workers(n: int = 1):
    """Within the block, processes started by joblib get ``NUMBA_NUM_THREADS = n`` (restored after):
    one FDTD thread per worker, since two Numba thread pools on 2 cores slow each other badly."""
    if int(n) < 1:
        raise ValueError(f"a worker needs at least 1 Numba thread; got {n}")
    saved = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = str(int(n))
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("NUMBA_NUM_THREADS", None)
        else:
            os.environ["NUMBA_NUM_THREADS"] = saved
