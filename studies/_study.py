"""The frame every study shares, so that a study is its presets, its ``run`` and its ``render``.

A study module ends with ``STUDY = Study("name", __doc__, PRESETS, _run, render, FILES)``, ``main =
STUDY.main`` and ``if __name__ == "__main__": module_main(__spec__)``, and is named in
:mod:`studies.registry`; the frame owns the command line, the output folder and its ``config.json``,
the resume check, the timings, the provenance and the results page's plumbing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
import pandas as pd

from common.parallel import map_tasks  # noqa: F401  (the studies' one serial / joblib / Dask map)

from .report import prepare_output, provenance, provenance_line, write_results

#: Every study's sizes, smallest first.
SIZES = ("smoke", "quick", "full")
_SIZE_HELP = dict(smoke="tiny size that checks the wiring in seconds", quick="small real run", full="the paper's size")


def presets(base: dict, **overrides: dict) -> dict[str, dict]:
    """Each size's settings: ``base`` with the size's ``overrides`` (``smoke=dict(...)``; a size
    without them is ``base``). An override names a setting of ``base``: a misspelt one is refused."""
    unknown = sorted(set(overrides) - set(SIZES))
    if unknown:
        raise ValueError(f"unknown preset sizes {unknown}; valid sizes are {list(SIZES)}")
    for size, extra in overrides.items():
        if set(extra) - set(base):
            raise ValueError(f"the {size} preset sets {sorted(set(extra) - set(base))}, which the base does not have")
    return {size: dict(base, **overrides.get(size, {})) for size in SIZES}


@dataclass(frozen=True)
class Study:
    """A study: its name (``python -m studies NAME``, ``results.json``'s ``study``), its module's
    docstring (the ``--help``), its presets (:func:`presets`), ``run`` (computes the folder's files from
    a :class:`Run` and ends with :meth:`Run.write_results`; ``main`` returns what it returns) and
    ``render`` (the results page from a :class:`Page` alone).

    Attributes:
        files: the files the page is rendered from and shows (``studies publish`` copies them), or a
            function of the page's ``results.json`` giving them.
        options: adds the study's own options to its parser.
        configure: ``(cfg, args)``: checks the settings (ValueError, before anything is written) and
            applies the options to ``cfg``, the preset; returns the settings ``config.json`` records
            and a resume must match, or None where they are ``cfg``.
        overrides: ``{setting: help}``: preset settings the command line may set (``--setting``,
            dashes for underscores), typed like the preset's value (a list takes one or more).
        workers: what ``--workers`` does, or None for a study without workers.
        resumable: settings a resume may change: those that choose which keyed part files a run
            covers (table1's cells and runs), where the page holds the parts this run asks for.
    """

    name: str
    doc: str
    presets: Mapping[str, dict]
    run: Callable[[Run], object]
    render: Callable[[Page], str]
    files: tuple[str, ...] | Callable[[dict], tuple[str, ...]]
    options: Callable[[argparse.ArgumentParser], None] | None = None
    configure: Callable[[dict, argparse.Namespace], dict | None] | None = None
    overrides: Mapping[str, str] = field(default_factory=dict)
    workers: str | None = None
    resumable: tuple[str, ...] = ()

    def __post_init__(self):
        if tuple(self.presets) != SIZES:
            raise ValueError(f"study {self.name!r} has presets {list(self.presets)}; a study has {list(SIZES)}")
        fixed = sorted({"study", "preset", "seed"} & set(self.resumable))
        if fixed:
            raise ValueError(f"study {self.name!r} lets a resume change {fixed}, which name the run itself")
        untyped = [
            k for k in self.overrides if any(isinstance(p.get(k), (bool, type(None))) for p in self.presets.values())
        ]
        if untyped:
            raise ValueError(f"study {self.name!r} overrides {untyped}, which a preset lacks or holds as a flag")

    def parser(self) -> argparse.ArgumentParser:
        """The command line: ``--smoke | --quick | --full`` (default quick), ``--seed``, ``--out``,
        ``--resume``, ``--workers`` (default 2, or 1 on a one-core machine) and the study's options."""
        ap = argparse.ArgumentParser(
            f"python -m studies {self.name}", description=self.doc, formatter_class=argparse.RawDescriptionHelpFormatter
        )
        group = ap.add_mutually_exclusive_group()
        for size in SIZES:
            group.add_argument(f"--{size}", dest="preset", action="store_const", const=size, help=_SIZE_HELP[size])
        ap.set_defaults(preset="quick")
        ap.add_argument("--seed", type=int, default=0, help="random seed")
        ap.add_argument("--out", type=Path, required=True, help="output folder")
        ap.add_argument("--resume", action="store_true", help="continue a run in its folder, with the same settings")
        if self.workers is not None:
            ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help=self.workers)
        for key, text in self.overrides.items():
            value = self.presets["quick"][key]
            many = isinstance(value, (list, tuple))
            kind = type(value[0] if many else value)
            ap.add_argument(
                f"--{key.replace('_', '-')}", type=kind, nargs="+" if many else None, default=None, help=text
            )
        if self.options is not None:
            self.options(ap)
        return ap

    def prepare(self, argv=None) -> Run:
        """Everything before the computation: parse ``argv``, take the preset with its overrides,
        refuse a resume with other settings, write ``config.json`` and ``versions.json``."""
        started = time.perf_counter()
        args = self.parser().parse_args(argv)
        cfg = dict(self.presets[args.preset])
        cfg.update({k: getattr(args, k) for k in self.overrides if getattr(args, k) is not None})
        settings = self.configure(cfg, args) if self.configure is not None else None
        config = dict(study=self.name, preset=args.preset, seed=args.seed)
        config.update(cfg if settings is None else settings)
        if args.resume:
            _refuse_other_settings(Path(args.out), config, self.resumable)
        return Run(self, prepare_output(args.out, config, args.resume), cfg, args, argv, started)

    def main(self, argv=None):
        """Run the study from its command line ``argv`` (default ``sys.argv``); returns what ``run`` returns."""
        matplotlib.use("Agg")  # figures go to files, whatever display the machine has
        return self.run(self.prepare(argv))

    def results_page(self, folder) -> str:
        """The results page of a folder this study wrote, from the folder's files alone."""
        return self.render(Page(folder))

    def result_files(self, meta: dict) -> tuple[str, ...]:
        """The files the page of ``meta`` (its ``results.json``) is rendered from and shows."""
        return tuple(self.files(meta) if callable(self.files) else self.files)


def _refuse_other_settings(out: Path, config: dict, resumable) -> None:
    """A resume continues the run its ``config.json`` describes: one with other settings would mix
    the two runs' part files under the second's provenance, so it is refused, naming what differs."""
    path = out / "config.json"
    if not path.exists():
        return
    old, new = json.loads(path.read_text()), json.loads(json.dumps(config, default=str))  # both as the file holds them
    shown = lambda d, k: repr(d[k]) if k in d else "absent"  # noqa: E731
    same = lambda k: k in old and k in new and json.dumps(old[k], sort_keys=True) == json.dumps(new[k], sort_keys=True)  # noqa: E731
    keys = [k for k in dict.fromkeys([*new, *old]) if k not in ("started", *resumable)]
    differ = [f"{k}: {shown(old, k)} there, {shown(new, k)} now" for k in keys if not same(k)]
    if differ:
        raise ValueError(
            f"{out} holds results made with other settings ({'; '.join(differ)}); resume with the same preset and "
            "options or choose another --out"
        )


@dataclass(frozen=True)
class Run:
    """One run of a study: its output folder, ``cfg`` (the preset with the command line's
    overrides), the parsed command line and the stages' timings (seconds by stage)."""

    study: Study
    out: Path
    cfg: dict
    args: argparse.Namespace
    argv: list | None
    started: float
    timings: dict = field(default_factory=dict)

    @contextmanager
    def timed(self, stage: str):
        """Time the block as ``stage`` of the timings."""
        start = time.perf_counter()
        yield
        self.timings[stage] = time.perf_counter() - start

    def write_results(self, **extra) -> str:
        """Write ``timings.csv`` (``stage, seconds``, where the run timed stages), ``results.json`` (the
        provenance, with ``extra``), the results page and ``report.html``; return the page."""
        if self.timings:
            stages = pd.DataFrame(dict(stage=list(self.timings), seconds=list(self.timings.values())))
            stages.to_csv(self.out / "timings.csv", index=False)
        meta = provenance(self.study.name, self.args.preset, self.argv, self.started, **extra)
        return write_results(self.out, meta)


class Page:
    """A results folder as its ``render`` reads it: ``meta`` (its ``results.json``) and its CSVs."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.meta = json.loads((self.folder / "results.json").read_text())

    def csv(self, name: str) -> pd.DataFrame:
        return pd.read_csv(self.folder / name)

    def provenance(self, more: str = "") -> str:
        """The first paragraph: who wrote the page, when and how (:func:`studies.report.provenance_line`), then ``more``."""
        return provenance_line(self.meta) + more

    def markdown(self, title: str, *blocks, aside: str = "") -> str:
        """This folder's page: :func:`markdown_page` of its provenance."""
        return markdown_page(self.meta, title, *blocks, aside=aside)


def markdown_page(meta: dict, title: str, *blocks, aside: str = "") -> str:
    """A results page: ``# title (PRESET preset)`` (``aside`` added in the brackets), then each block
    (a line, or a list of lines), each followed by a blank line."""
    lines = [f"# {title} ({meta.get('preset')} preset{aside})", ""]
    for block in blocks:
        lines += [block] if isinstance(block, str) else block
        lines.append("")
    return "\n".join(lines)


def markdown_table(head: str, rows: Iterable[str]) -> list[str]:
    """The lines of a markdown table: ``head`` and each row are the cells joined by `` | ``."""
    return [f"| {head} |", "|" + " --- |" * (head.count(" | ") + 1), *(f"| {row} |" for row in rows)]


def figure(name: str, alt: str | None = None) -> str:
    """The markdown of the folder's figure ``name``, its stem the alt text unless ``alt``."""
    return f"![{Path(name).stem if alt is None else alt}]({name})"


def save_figure(fig, path, *, tight: bool = False, **savefig) -> None:
    """Write ``fig`` to ``path`` (``savefig``'s options; ``tight``: its layout tightened first) and close it."""
    import matplotlib.pyplot as plt

    if tight:
        fig.tight_layout()
    fig.savefig(path, **savefig)
    plt.close(fig)


def check_names(names, valid, what: str) -> None:
    """Refuse any of ``names`` that is not one of ``valid``, listing the valid ones."""
    bad = [n for n in names if n not in valid]
    if bad:
        raise ValueError(f"unknown {what} {bad}; valid {what}s are {list(valid)}")


def module_main(spec) -> None:
    """``python -m studies.NAME`` (``spec``: its ``__spec__``) run as ``python -m studies NAME``, from the
    module imported under its own name: joblib's workers find its functions in ``studies.NAME``, not ``__main__``."""
    from .registry import get  # here: the registry imports the study modules

    get(spec.name.rpartition(".")[2]).main(sys.argv[1:])
