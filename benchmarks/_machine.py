"""What machine a benchmark ran on (printed with its figures), and the timing rule they share."""

import os
import platform
import subprocess
import time
from pathlib import Path


def describe() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count()
    return f"{cpu}, {cores} cores usable, Python {platform.python_version()}, {platform.system()} {platform.machine()}"


def revision() -> str:
    """The commit the benchmark's code is at (``git describe``: the hash, ``-dirty`` with uncommitted
    changes), or ``unknown`` outside a git checkout."""
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            check=True,
        )
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return out.stdout.strip()


def best_time(fun, repeat: int) -> float:
    """Fastest wall time (s) of ``repeat`` calls of ``fun()``: the least disturbed by other load."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t)
    return min(times)


def report(lines, out=None) -> None:
    """Print a benchmark's report (its lines) and, with ``out`` (a path), write it there too."""
    text = "\n".join(lines)
    print(text)
    if out is not None:
        Path(out).write_text(text + "\n")
