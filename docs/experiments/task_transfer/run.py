"""Task transfer: how much of a task's optimum the optimum of a nearby task keeps, against the task distance.

The memorizer of ``studies generalization`` drives to the optimum of the nearest training task; in
P2 focus it keeps 0.54 of a test task's optimum, the learned controllers about as much. How fast
does an optimum stop serving its neighbours? For anchor tasks drawn from a family's distribution
(a seed of their own, none of the family's streams) and, per anchor, one neighbour at each task
distance ``d`` (source and region centre moved together along a random direction of task space,
inside the family's bounds), on the T-matrix (steady state, no FDTD, no learning):

- each task's optimum: the best of ``starts`` GBO starts from the validation layout stream, and for
  a neighbour one more start from the anchor's optimum (so the ratio below is at most 1 in focus,
  at least 1 in suppression);
- the transfer ratio: the neighbour's metric at the anchor's optimal layout over its own optimum.

Outputs in ``--out``: ``starts/`` (one JSON per GBO start: resumable), ``tasks.csv``, ``transfer.csv``,
``transfer.png``, ``summary.txt`` (medians per distance, with the commit), ``config.json``.

    python docs/experiments/task_transfer/run.py --quick --out ../runs/task_transfer
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT))

PRESETS = {
    "smoke": dict(anchors=1, distances=[0.5, 2.0], starts=2),
    "quick": dict(anchors=6, distances=[0.25, 0.5, 1.0, 1.5, 2.0, 3.0], starts=8),
    "full": dict(anchors=12, distances=[0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0], starts=12),
}
CONFIG = "P2"


def _inside(family, task) -> bool:
    src_ok = any(b[0] <= task.source[0] <= b[1] and b[2] <= task.source[1] <= b[3] for b in family.source_boxes)
    if family.task != "focus":
        return src_ok
    c, (cx, cy) = family.region_centers, task.region_center
    return src_ok and c[0] <= cx <= c[1] and c[2] <= cy <= c[3]


def tasks_of(family_name: str, anchors: int, distances, seed: int) -> list[dict]:
    """Anchors drawn from the family's distribution and one neighbour per distance, as rows."""
    from control.families import TaskSpec, get_family

    fam = get_family(family_name)
    rng = np.random.default_rng([seed, 7919])
    rows = []
    for a in range(anchors):
        anchor = fam._draw(rng)
        rows.append(dict(family=family_name, anchor=a, distance=0.0, task=_encode(anchor)))
        for d in distances:
            for _ in range(10000):
                v = rng.normal(size=4 if fam.task == "focus" else 2)
                v *= d / np.linalg.norm(v)
                src = np.add(anchor.source, v[:2])
                region = None
                if fam.task == "focus":
                    region = tuple(np.add(anchor.region, [v[2], v[2], v[3], v[3]]))
                nb = TaskSpec(fam.task, src, region)
                if _inside(fam, nb):
                    break
            else:
                raise RuntimeError(f"no neighbour at {d} m of anchor {a} inside family {family_name}")
            assert abs(nb.distance(anchor) - d) < 1e-9
            rows.append(dict(family=family_name, anchor=a, distance=float(d), task=_encode(nb)))
    return rows


def _encode(spec) -> str:
    return json.dumps(
        dict(task=spec.task, source=list(spec.source), region=None if spec.region is None else list(spec.region))
    )


def _decode(text: str):
    from control.families import TaskSpec

    d = json.loads(text)
    return TaskSpec(d["task"], d["source"], d["region"])


def run_start(job: dict) -> dict:
    """One GBO start on one task (from validation layout ``start``, or from ``initial``)."""
    import control
    from control.scenarios import get_configuration

    spec = _decode(job["task"])
    config = spec.configuration(get_configuration(CONFIG))
    initial = None if job.get("initial") is None else np.array([float(v) for v in job["initial"].split()])
    res = control.optimize_layout(config, spec.task, initial=initial, seed=job["start"], stream="validation")
    return dict(job, metric=float(res.metric), state=" ".join(repr(float(v)) for v in res.state))


def metric_at(task_text: str, state_text: str) -> float:
    """The T-matrix metric (Pa^2 m^2) of a layout on a task."""
    from control.gbo import LayoutObjective
    from control.robot import Robot
    from control.scenarios import get_configuration

    spec = _decode(task_text)
    robot = Robot(spec.configuration(get_configuration(CONFIG)))
    return float(LayoutObjective(robot, spec.task).value(np.array([float(v) for v in state_text.split()])))


def _path(out: Path, job: dict) -> Path:
    kind = "b" if job.get("initial") is not None else "s"
    return out / "starts" / f"{job['family']}_{job['anchor']:02d}_{job['distance']:.2f}_{kind}{job['start']:02d}.json"


def _best(rows: list, sense: int) -> dict:
    return max(rows, key=lambda r: sense * r["metric"])


def main(argv=None) -> None:
    from studies.generalization import cached_map

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    size = ap.add_mutually_exclusive_group()
    for name in PRESETS:
        size.add_argument(f"--{name}", dest="preset", action="store_const", const=name)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--families", nargs="+", default=["focus", "suppress"])
    args = ap.parse_args(argv)
    preset = args.preset or "quick"
    cfg = dict(PRESETS[preset], preset=preset, seed=args.seed, families=args.families, config=CONFIG)
    out = args.out
    (out / "starts").mkdir(parents=True, exist_ok=True)
    cfg_path = out / "config.json"
    if cfg_path.exists() and json.loads(cfg_path.read_text()).get("settings") != cfg:
        raise SystemExit(f"{out} holds a run with other settings; use another --out")
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    import numpy
    import scipy

    cfg_path.write_text(
        json.dumps(dict(settings=cfg, commit=commit, numpy=numpy.__version__, scipy=scipy.__version__), indent=1)
    )
    tasks = [r for f in args.families for r in tasks_of(f, cfg["anchors"], cfg["distances"], args.seed)]
    pd.DataFrame(tasks).to_csv(out / "tasks.csv", index=False)
    jobs = [dict(t, start=s, initial=None) for t in tasks for s in range(cfg["starts"])]
    cached_map(run_start, jobs, lambda j: _path(out, j), args.workers, "GBO starts")
    done = [json.loads(_path(out, j).read_text()) for j in jobs]
    from control.families import get_family

    anchors = {}
    for r in done:
        if r["distance"] == 0.0:
            anchors.setdefault((r["family"], r["anchor"]), []).append(r)
    anchor_best = {k: _best(v, 1 if get_family(k[0]).task == "focus" else -1) for k, v in anchors.items()}
    basin = [
        dict(t, start=0, initial=anchor_best[(t["family"], t["anchor"])]["state"]) for t in tasks if t["distance"] > 0
    ]
    cached_map(run_start, basin, lambda j: _path(out, j), args.workers, "basin starts")
    done += [json.loads(_path(out, j).read_text()) for j in basin]
    rows = []
    for t in tasks:
        if t["distance"] == 0.0:
            continue
        sense = 1 if get_family(t["family"]).task == "focus" else -1
        own = [
            r for r in done if (r["family"], r["anchor"], r["distance"]) == (t["family"], t["anchor"], t["distance"])
        ]
        best = _best(own, sense)
        transferred = metric_at(t["task"], anchor_best[(t["family"], t["anchor"])]["state"])
        rows.append(
            dict(
                family=t["family"],
                anchor=t["anchor"],
                distance=t["distance"],
                optimum=best["metric"],
                optimum_from="anchor" if best.get("initial") else f"start {best['start']}",
                transferred=transferred,
                ratio=transferred / best["metric"],
            )
        )
    table = pd.DataFrame(rows)
    table.to_csv(out / "transfer.csv", index=False)
    lines = [f"task transfer at commit {commit} ({preset}, seed {args.seed}, configuration {CONFIG})", ""]
    for fam, g in table.groupby("family"):
        lines.append(f"{fam}: the neighbour's metric at the anchor's optimum over the neighbour's own optimum")
        lines.append("  distance m | median | min | max | anchors | optimum from the anchor's start")
        for d, h in g.groupby("distance"):
            lines.append(
                f"  {d:10.2f} | {h.ratio.median():6.3f} | {h.ratio.min():6.3f} | {h.ratio.max():6.3f} | {len(h):7d} | "
                f"{int((h.optimum_from == 'anchor').sum())}"
            )
        lines.append("")
    (out / "summary.txt").write_text("\n".join(lines))
    print("\n".join(lines))
    _figure(table, out / "transfer.png")


def _figure(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fams = sorted(table.family.unique())
    fig, axes = plt.subplots(1, len(fams), figsize=(5.5 * len(fams), 4), squeeze=False)
    for ax, fam in zip(axes[0], fams):
        g = table[table.family == fam]
        for a, h in g.groupby("anchor"):
            ax.plot(h.distance, h.ratio, "o-", color="0.7", lw=0.8)
        med = g.groupby("distance").ratio.median()
        ax.plot(med.index, med.values, "s-", color="C0", lw=2, label="median over anchors")
        ax.axhline(1.0, color="k", lw=0.6)
        ax.set_xlabel("task distance (m)")
        ax.set_ylabel("transfer ratio")
        better = "lower" if fam == "suppress" else "higher"
        ax.set_title(
            f"{CONFIG} {fam}: the anchor's optimum on its neighbour\n(over the neighbour's own; {better} is better)"
        )
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
