"""common: the records written beside results name no machine folder; lazy package exports."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from common.provenance import portable


def test_portable_writes_absolute_paths_relative_to_the_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runs = tmp_path.parent / "runs" / "x"
    args = ["--out", str(runs), f"--models={tmp_path / 'm'}", "relative/p", "--quick", 3]
    assert portable(args) == ["--out", os.path.join("..", "runs", "x"), "--models=m", "relative/p", "--quick", 3]
    assert portable({"data": [str(tmp_path / "a"), "b"], "n": 1.5}) == {"data": ["a", "b"], "n": 1.5}
    assert portable(tmp_path / "a" / "b") == Path("a", "b")
    assert portable(("/",)) == (os.path.relpath("/"),)


def test_control_exports_lazily_and_names_what_it_lacks():
    """``import control.scenarios`` loads neither the environment nor gymnasium; every public name
    resolves on use; an unknown one raises AttributeError naming it."""
    code = (
        "import sys, control.scenarios\n"
        "print(any(m.startswith(('gymnasium', 'control.env', 'scatter.fdtd')) for m in sys.modules))\n"
        "import control\n"
        "print(all(getattr(control, n) is not None for n in control.__all__), 'make_env' in dir(control))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "True"]
    import control

    with pytest.raises(AttributeError, match="module 'control' has no attribute 'nope'"):
        control.nope  # noqa: B018
