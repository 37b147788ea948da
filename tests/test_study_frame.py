"""The frame every study shares (``studies._study``, ``studies.registry``): each study's module door,
the refusal of a resume with other settings, the registry and its errors, the import graph of the
package, presets and the task map."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from studies import registry
from studies._study import Study, map_tasks, markdown_table, presets
from studies.report import render

ROOT = Path(__file__).parents[1]


@pytest.mark.parametrize("name", registry.STUDIES)
def test_every_study_runs_as_its_module(name):
    """``python -m studies.NAME`` hands over to the study (it once did nothing for four of them);
    a study with workers says ``--workers``."""
    done = subprocess.run(
        [sys.executable, "-m", f"studies.{name}", "--help"], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith(f"usage: python -m studies {name} [-h] [--smoke | --quick | --full]")
    study = registry.get(name)
    assert study.doc.strip().splitlines()[0] in done.stdout
    assert ("--workers" in done.stdout) == (study.workers is not None)
    assert ("--jobs" in done.stdout) == (name == "gbo")  # gbo's deprecated spelling of --workers


@pytest.mark.parametrize("name", registry.STUDIES)
def test_a_resume_with_other_settings_is_refused(name, tmp_path):
    """Every study refuses to resume a folder with another preset or seed, naming what differs, before
    it computes anything (``prepare`` writes ``config.json`` and ``versions.json`` only); the same
    settings resume."""
    study, out = registry.get(name), str(tmp_path / name)
    study.prepare(["--smoke", "--out", out])
    (tmp_path / name / "part.csv").write_text("x\n")  # what a killed run leaves: results to continue from
    study.prepare(["--smoke", "--out", out, "--resume"])
    with pytest.raises(
        ValueError, match=r"holds results made with other settings \(preset: 'smoke' there, 'quick' now"
    ):
        study.prepare(["--quick", "--out", out, "--resume"])
    with pytest.raises(ValueError, match="seed: 0 there, 1 now"):
        study.prepare(["--smoke", "--out", out, "--resume", "--seed", "1"])
    assert sorted(p.name for p in (tmp_path / name).iterdir()) == ["config.json", "part.csv", "versions.json"]
    assert json.loads((tmp_path / name / "config.json").read_text())["preset"] == "smoke"


def test_a_resume_may_extend_a_table_but_not_change_its_runs(tmp_path):
    """table1's runs are keyed part files: a resume may ask for more runs or other methods, not for
    another planner; gbo's cells are parts too, but of one set of configurations."""
    table1, out = registry.get("table1"), str(tmp_path / "t")
    table1.prepare(["--smoke", "--out", out])
    table1.prepare(["--smoke", "--out", out, "--resume", "--seeds", "3", "--methods", "random", "gbo"])
    with pytest.raises(ValueError, match=r"\(mpc: \{.*'goals'.*\} there, \{.*\} now\)"):
        table1.prepare(["--smoke", "--out", out, "--resume", "--no-goals"])
    gbo, out = registry.get("gbo"), str(tmp_path / "g")
    gbo.prepare(["--smoke", "--out", out])
    with pytest.raises(ValueError, match=r"\(configs: \['P1'\] there, \['P2'\] now\)"):
        gbo.prepare(["--smoke", "--out", out, "--resume", "--configs", "P2"])
    gbo.prepare(["--smoke", "--out", out, "--resume", "--workers", "1"])  # the workers change no result


def test_gbo_keeps_jobs_as_a_deprecated_spelling_of_workers(tmp_path, capsys):
    gbo = registry.get("gbo")
    assert gbo.prepare(["--smoke", "--out", str(tmp_path / "a"), "--jobs", "3"]).args.workers == 3
    assert "--jobs is deprecated: use --workers" in capsys.readouterr().err
    assert gbo.prepare(["--smoke", "--out", str(tmp_path / "b"), "--workers", "3"]).args.workers == 3
    assert "deprecated" not in capsys.readouterr().err


def test_an_unknown_study_is_named_with_the_valid_ones(tmp_path):
    with pytest.raises(
        ValueError, match=r"unknown study 'nonesuch'; valid studies are \['ablation', 'active_rounds', 'broadband', "
    ):
        registry.get("nonesuch")
    (tmp_path / "results.json").write_text(json.dumps({"study": "nonesuch", "preset": "smoke"}))
    with pytest.raises(ValueError, match=r"names study 'nonesuch'; valid studies are \['ablation', "):
        render(tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "studies", "nonesuch", "--smoke"], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert done.returncode == 2 and "unknown study 'nonesuch'; valid studies are ['ablation', " in done.stderr


def test_the_registry_names_every_study_once():
    """Each module that defines a ``STUDY`` is in the registry under the study's own name."""
    modules = sorted(p.stem for p in (ROOT / "studies").glob("*.py") if "\nSTUDY = Study(" in p.read_text())
    assert sorted(registry.STUDIES) == modules and len(set(registry.STUDIES)) == len(modules) == 17
    assert [registry.get(name).name for name in registry.STUDIES] == list(registry.STUDIES)


def _imports(path: Path) -> set[str]:
    """The modules of ``studies`` that ``path`` imports, at its top or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.level == 1 or (node.module or "").startswith("studies")):
            module = (node.module or "").removeprefix("studies").lstrip(".")
            found |= {module} if module else {a.name for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name.removeprefix("studies.") for a in node.names if a.name.startswith("studies.")}
    return found


def test_the_studies_package_has_no_import_cycle():
    """No module of ``studies`` imports one that imports it back, also through others and through
    imports inside functions (``__main__``, ``html`` and ``report`` once did: the registry lived in
    ``__main__``). The registry's lookup by name is not an import statement and not counted."""
    files = {p.stem: p for p in (ROOT / "studies").glob("*.py")}
    graph = {name: _imports(path) & set(files) for name, path in files.items()}
    assert {"registry"} <= graph["report"] and {"registry"} <= graph["html"] and "report" in graph["__main__"]

    def cycle(name, path):
        for nxt in sorted(graph[name]):
            if nxt in path:
                return [*path[path.index(nxt) :], nxt]
            found = cycle(nxt, [*path, nxt])
            if found:
                return found
        return None

    for name in sorted(graph):
        assert cycle(name, [name]) is None, " -> ".join(cycle(name, [name]))


def test_presets_are_a_base_and_each_size_s_overrides():
    sizes = presets(dict(a=1, b=[2]), smoke=dict(a=0))
    assert sizes == {"smoke": {"a": 0, "b": [2]}, "quick": {"a": 1, "b": [2]}, "full": {"a": 1, "b": [2]}}
    with pytest.raises(ValueError, match=r"the smoke preset sets \['c'\], which the base does not have"):
        presets(dict(a=1), smoke=dict(c=0))
    with pytest.raises(
        ValueError, match=r"unknown preset sizes \['tiny'\]; valid sizes are \['smoke', 'quick', 'full'\]"
    ):
        presets(dict(a=1), tiny=dict(a=0))
    with pytest.raises(
        ValueError, match=r"study 'x' has presets \['quick'\]; a study has \['smoke', 'quick', 'full'\]"
    ):
        Study("x", "", {"quick": {}}, print, print, ())
    with pytest.raises(ValueError, match=r"study 'x' lets a resume change \['seed'\]"):
        Study("x", "", sizes, print, print, (), resumable=("seed",))


def test_a_markdown_table_from_its_cells():
    assert markdown_table("a | b", ["1 | 2", "3 | 4"]) == ["| a | b |", "| --- | --- |", "| 1 | 2 |", "| 3 | 4 |"]


def test_the_task_map_gives_the_same_pairs_here_and_in_worker_processes():
    here = list(map_tasks(lambda t: t * t, range(5), workers=1))
    assert here == [(t, t * t) for t in range(5)]  # in order, in this process
    assert sorted(map_tasks(lambda t: t * t, range(5), workers=2)) == here  # a lambda, in two joblib processes
