"""Lazy package exports (PEP 562): a package's public names, each imported from its module on first use.

A package whose ``__init__`` imported every module would make ``import package.small_module``
load the whole package (for ``control``: the environment, the FDTD and gymnasium, when a model only
needs ``control.scenarios``). With ``lazy_exports`` the ``__init__`` names where each public name
lives and imports nothing until one is asked for.
"""

from __future__ import annotations

import importlib

__all__ = ["lazy_exports"]


def lazy_exports(package: str, names: dict[str, str]):
    """``(__getattr__, __dir__, __all__)`` for ``package`` whose public ``names`` map to the
    submodule (relative, without the dot) that defines each.

    Example, in a package's ``__init__.py``::

        __getattr__, __dir__, __all__ = lazy_exports(__name__, {"make_env": "env", "Robot": "robot"})
    """
    exports = dict(names)

    def __getattr__(name: str):
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{exports[name]}"), name)
        globals_ = importlib.import_module(package).__dict__
        globals_[name] = value  # later lookups skip __getattr__
        return value

    def __dir__():
        return sorted(set(importlib.import_module(package).__dict__) | set(exports))

    return __getattr__, __dir__, list(exports)
