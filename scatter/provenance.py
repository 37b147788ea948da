"""Versions of Python and of the packages that produced a result (written beside every result)."""

from __future__ import annotations

import platform
import sys
from importlib import metadata

__all__ = ["versions"]

PACKAGES = ("wavecontrol", "numpy", "scipy", "numba", "pandas", "matplotlib", "torch", "h5py", "cvxpy", "gymnasium")


def versions() -> dict:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for pkg in PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out
