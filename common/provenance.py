"""Provenance written beside every result: versions of Python and of the packages, the code's commit."""

from __future__ import annotations

import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["versions", "commit", "machine", "portable"]

PACKAGES = ("wavecontrol", "numpy", "scipy", "numba", "pandas", "matplotlib", "torch", "h5py", "cvxpy", "gymnasium")


def versions() -> dict:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for pkg in PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def commit() -> tuple[str | None, bool]:
    """The git commit of the code and whether tracked files differ from it; ``(None, False)``
    outside a checkout."""
    here = Path(__file__).parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None, False
    return head, bool(status)


def portable(value):
    """``value`` with every absolute path in it written relative to the current directory: a
    command line's arguments (a list, each argument, or the ``--opt=PATH`` form), a path, or a
    structure of them (dicts, lists), so that a record written beside a result names no folder of
    the machine it ran on (``/home/me/runs/x`` from ``/home/me/wavecontrol`` is ``../runs/x``)."""
    import os

    if isinstance(value, dict):
        return {k: portable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(portable(v) for v in value)
    if isinstance(value, Path):
        return Path(portable(str(value)))
    if not isinstance(value, str):
        return value
    if value.startswith("--") and "=" in value:
        flag, _, rest = value.partition("=")
        return f"{flag}={portable(rest)}"
    return os.path.relpath(value) if os.path.isabs(value) else value


def machine() -> str:
    """The processor's model name and the cores this process may use, e.g. ``Intel Xeon ..., 2 cores``."""
    import os

    name = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{name}, {cores} cores"
