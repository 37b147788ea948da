"""Study plumbing: output folders, configuration and versions beside results, tidy tables."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import pandas as pd

from scatter.provenance import versions

PRESETS = ("smoke", "quick", "full")

#: The columns every study table carries (issue 4): one row per (config, task, method, seed).
TIDY_COLUMNS = ("config", "task", "method", "seed", "metric")


def study_parser(description: str, default_preset: str = "quick") -> argparse.ArgumentParser:
    """The common command line: ``--smoke | --quick | --full``, ``--seed``, ``--out``, ``--resume``."""
    ap = argparse.ArgumentParser(description=description)
    group = ap.add_mutually_exclusive_group()
    for p in PRESETS:
        group.add_argument(f"--{p}", dest="preset", action="store_const", const=p,
                           help={"smoke": "tiny size that checks the wiring in seconds",
                                 "quick": "small real run", "full": "the paper's size"}[p])
    ap.set_defaults(preset=default_preset)
    ap.add_argument("--seed", type=int, default=0, help="random seed")
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--resume", action="store_true", help="continue in a folder that already holds results")
    return ap


def prepare_output(out: Path, config: dict, resume: bool = False) -> Path:
    """Create ``out``, refusing one that already holds results unless ``resume``; write
    ``config.json`` and ``versions.json`` there."""
    out = Path(out)
    if (out / "config.json").exists() and not resume:
        raise ValueError(f"{out} already holds results (config.json); pass --resume or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    stamped = dict(config, started=time.strftime("%Y-%m-%dT%H:%M:%S"))
    (out / "config.json").write_text(json.dumps(stamped, indent=2, default=str))
    (out / "versions.json").write_text(json.dumps(versions(), indent=2))
    return out


def save_table(df: pd.DataFrame, out: Path, name: str, floatfmt: str = ".4g") -> str:
    """Write ``name.csv`` and ``name.md`` in ``out``; return the markdown."""
    df.to_csv(Path(out) / f"{name}.csv", index=False)
    md = df.to_markdown(index=False, floatfmt=floatfmt)
    (Path(out) / f"{name}.md").write_text(md + "\n")
    return md
