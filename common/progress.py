"""Progress bars for long work (tqdm), or a silent stand-in when they are off."""

from __future__ import annotations

__all__ = ["progress_bar"]


class _Silent:
    def update(self, n=1):
        pass

    def set_postfix(self, **kwargs):
        pass

    def close(self):
        pass


def progress_bar(enabled: bool, total: int, desc: str, unit: str = "it", leave: bool = True):
    """A tqdm bar of ``total`` steps, or an object with the same methods that prints nothing."""
    if not enabled:
        return _Silent()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=leave)
