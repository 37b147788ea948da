"""Study plumbing: output folders, configuration and versions beside results, tidy tables, and
results pages (markdown rendered from a study's own output files, with their provenance)."""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import pandas as pd

from common.provenance import versions

from .registry import STUDIES, get


def prepare_output(out: Path, config: dict, resume: bool = False) -> Path:
    """Create ``out``, refusing one that already holds results unless ``resume``; write
    ``config.json`` and ``versions.json`` there. A folder in which a run stopped before writing any
    result (only those two files, and empty folders) holds nothing to lose: a plain rerun takes it."""
    out = Path(out)
    if not resume and _holds_results(out):
        raise ValueError(f"{out} already holds results ({_holds_results(out)}); pass --resume or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    stamped = dict(config, started=time.strftime("%Y-%m-%dT%H:%M:%S"))
    (out / "config.json").write_text(json.dumps(stamped, indent=2, default=str))
    (out / "versions.json").write_text(json.dumps(versions(), indent=2))
    return out


def _holds_results(out: Path) -> str | None:
    """The first file under ``out`` that a run wrote beyond its ``config.json`` and ``versions.json``."""
    if not (Path(out) / "config.json").exists():
        return None
    for path in sorted(Path(out).rglob("*")):
        if path.is_file() and path.relative_to(out).as_posix() not in ("config.json", "versions.json"):
            return path.relative_to(out).as_posix()
    return None


def save_table(df: pd.DataFrame, out: Path, name: str, floatfmt: str = ".4g") -> str:
    """Write ``name.csv`` and ``name.md`` in ``out``; return the markdown."""
    df.to_csv(Path(out) / f"{name}.csv", index=False)
    md = df.to_markdown(index=False, floatfmt=floatfmt)
    (Path(out) / f"{name}.md").write_text(md + "\n")
    return md


def provenance(study: str, preset: str, argv, started: float, **extra) -> dict:
    """What a results page says of its run: the study, preset and command (its paths relative to the
    current folder: no folder of the machine in a page), the code's commit (and whether tracked files
    differed from it), the date, the machine and the wall time."""
    from common.provenance import commit, machine, portable

    head, dirty = commit()
    args = [str(a) for a in portable(list(sys.argv[1:] if argv is None else argv))]
    return dict(
        study=study,
        preset=preset,
        command=f"python -m studies {study} " + " ".join(args),
        commit=head,
        dirty=dirty,
        date=time.strftime("%Y-%m-%d"),
        machine=machine(),
        wall_s=time.perf_counter() - started,
        **extra,
    )


def provenance_line(meta: dict) -> str:
    """The first paragraph of a results page."""
    dirty = " (with uncommitted changes)" if meta.get("dirty") else ""
    return (
        f"Written by `{meta.get('command')}` at commit `{meta.get('commit')}`{dirty} on {meta.get('date')} "
        f"({meta.get('machine')}; {meta.get('wall_s', 0) / 60:.1f} min)."
    )


def write_results(out: Path, meta: dict) -> str:
    """Write ``results.json`` (the provenance), ``results.md``, the page the study's
    ``render(folder)`` makes of the files in ``out``, and ``report.html`` (:mod:`studies.html`);
    return the markdown page."""
    out = Path(out)
    (out / "results.json").write_text(json.dumps(meta, indent=2, default=str))
    page = render(out)
    (out / "results.md").write_text(page)
    from .html import write_report

    write_report(out)  # the same, with every table, figure and the provenance, in one offline page
    return page


def render(folder: Path) -> str:
    """The results page of a results folder, from its files alone (the study named in its
    ``results.json`` renders it)."""
    folder = Path(folder)
    meta_path = folder / "results.json"
    if not meta_path.exists():
        raise FileNotFoundError(f"{meta_path} not found: {folder} holds no study results page")
    name = json.loads(meta_path.read_text()).get("study")
    if name not in STUDIES:
        raise ValueError(f"{meta_path} names study {name!r}; valid studies are {sorted(STUDIES)}")
    return get(name).results_page(folder)


def publish(folder: Path, dest: Path) -> Path:
    """Copy a results folder's page, its provenance and the files it is rendered from (and its
    figures: the study's ``result_files``) to ``dest`` (the docs), checking first that the page
    renders from them."""
    folder, dest = Path(folder), Path(dest)
    if render(folder) != (folder / "results.md").read_text():  # also: the folder holds a page of a known study
        raise ValueError(f"{folder / 'results.md'} is not what its files render to: rerun the study")
    meta = json.loads((folder / "results.json").read_text())
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("results.md", "results.json", *get(meta["study"]).result_files(meta)):
        shutil.copy2(folder / name, dest / name)
    return dest
