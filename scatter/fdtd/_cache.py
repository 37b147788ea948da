"""Keep Numba's on-disk cache consistent with the sources.

Numba invalidates a cached function when its own file changes, not when a function it calls in
another module does (the time loop in ``driver.py`` compiles in the kernels of ``kernels.py`` and
``materials.py``). We stamp the cache folder with a hash of every source of this package and clear
the cached machine code when it differs.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

HERE = Path(__file__).resolve().parent


def source_digest() -> str:
    """sha256 of every source file of this package (what compiled code and cached fields depend on)."""
    return hashlib.sha256(b"".join(p.read_bytes() for p in sorted(HERE.glob("*.py")))).hexdigest()


def refresh() -> None:
    digest = source_digest()
    cache = HERE / "__pycache__"
    stamp = cache / "numba-sources.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        cache.mkdir(exist_ok=True)
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            try:
                f.unlink()
            except FileNotFoundError:  # another process cleared it first
                pass
        tmp = cache / f"numba-sources.{os.getpid()}.tmp"
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:  # a read-only install: Numba then compiles in memory
        pass
