"""Suppression task transfer: look for a P2 suppression family whose optima move with the task.

The registered ``suppress`` family (sources in a frame 2 m clear of the layout bounds [-8, 8]^2)
keeps 1.00-1.06 of a neighbour's optimum up to 3 m of task distance (docs/experiments/task_transfer):
its optimum is "both cylinders in the corner farthest from the source, one in the other's shadow",
whatever the source. Here candidate families (source boxes and the configuration's centre bounds,
both defined in :data:`CANDIDATES`) go through the same measurement as task_transfer/run.py, whose
helpers are imported: anchors drawn from the family (their own seed), one neighbour per task
distance (the source moved along a random direction, inside the family's boxes), each task's optimum
the best of ``starts`` GBO starts (T-matrix, validation layout stream) and for a neighbour one more
from its anchor's optimum, an anchor's optimum polished by one start from each of its neighbours'
best layouts (so that an anchor whose own starts all missed the optimum does not count the miss as
transfer; ``ratio_unpolished`` in transfer.csv is the ratio without it); the transfer ratio is the
neighbour's metric at its anchor's optimal layout over its own optimum (>= 1: lower is better in suppression). The density of each candidate
(task distance from a task to the nearest of N training tasks) is computed as in
task_transfer/density.py, and from the family's own 16 training and 8 test tasks.

Outputs in ``--out``: ``starts/`` (one JSON per GBO start: resumable), ``tasks.csv``,
``transfer.csv``, ``density.txt``, ``transfer.png``, ``summary.txt``, ``config.json``.

    python docs/experiments/suppress_transfer/run.py --quick --candidates near3 --out /work/runs/suppress_transfer/quick
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT))


def _task_transfer():
    """docs/experiments/task_transfer/run.py as a module (its name would clash with this file's)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "task_transfer_run", ROOT / "docs" / "experiments" / "task_transfer" / "run.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_tt = _task_transfer()
_best, _decode, _encode, _inside = _tt._best, _tt._decode, _tt._encode, _tt._inside

from control.families import TaskFamily, TaskSpec  # noqa: E402
from control.scenarios import get_configuration  # noqa: E402

PRESETS = {
    "smoke": dict(anchors=1, distances=[0.5, 2.0], starts=2),
    "screen": dict(anchors=4, distances=[1.0, 2.0, 3.0], starts=6),
    "quick": dict(anchors=6, distances=[0.5, 1.0, 1.5, 2.0, 3.0, 4.0], starts=8),
}
BASE = "P2"


def _frame(inner: float, outer: float) -> tuple:
    """Four boxes covering inner <= max(|x|, |y|) <= outer (m)."""
    return (
        (-outer, -inner, -outer, outer),
        (inner, outer, -outer, outer),
        (-inner, inner, inner, outer),
        (-inner, inner, -outer, -inner),
    )


#: name -> (family, configuration, whether the family's own validation accepts the pair).
#: P2: two r = 1 cylinders; a source must lie r + source_clearance = 2 m from the centre bounds.
def _candidates() -> dict:
    p2 = get_configuration(BASE)
    out = {}
    for name, bound, inner, outer in (
        ("frame8", 8.0, 10.0, 13.0),  # the registered suppress family (reference)
        ("near5", 5.0, 7.0, 10.0),  # bounds [-5, 5]^2, sources 2-5 m clear of them
        ("near3", 3.0, 5.0, 8.0),  # bounds [-3, 3]^2, sources 2-5 m clear of them
        ("near3w", 3.0, 5.0, 13.0),  # bounds [-3, 3]^2, sources 2-10 m clear of them
        ("near5t", 5.0, 7.0, 8.5),  # bounds [-5, 5]^2, sources 2-3.5 m clear of them
        ("near6", 6.0, 8.0, 11.0),  # bounds [-6, 6]^2, sources 2-5 m clear of them
    ):
        cfg = dataclasses.replace(p2, center_bounds=(-bound, bound))
        fam = TaskFamily(f"suppress_{name}", "suppress", _frame(inner, outer))
        fam.check_configuration(cfg)  # every layout of the bounds keeps the clearance from every source
        out[name] = (fam, cfg, True)
    # a source in a hole in the middle of the layout's bounds: not expressible (source_reach < 0 for
    # any source inside the centre bounds); measured on the T-matrix by bypassing the reach check, the
    # per-layout source clearance kept by the GBO constraints and the initial-layout draws
    for h in (2.0, 5.0):
        fam = TaskFamily(f"suppress_hole{h:g}", "suppress", ((-h, h, -h, h),))
        out[f"hole{h:g}"] = (fam, p2, fam.serves(p2))
    return out


CANDIDATES = _candidates()


def configuration(name: str, spec: TaskSpec):
    """The candidate's configuration in the task's world (the reach check bypassed only where the
    family's validation refuses the pair)."""
    fam, cfg, valid = CANDIDATES[name]
    if valid:
        return spec.configuration(cfg)
    return dataclasses.replace(cfg, world=spec.world(cfg.world))


def tasks_of(name: str, anchors: int, distances, seed: int) -> list[dict]:
    """task_transfer/run.py's ``tasks_of`` for a candidate: anchors drawn from the family, one
    neighbour per distance inside its boxes."""
    fam = CANDIDATES[name][0]
    rng = np.random.default_rng([seed, 7919])
    rows = []
    for a in range(anchors):
        anchor = fam._draw(rng)
        rows.append(dict(family=name, anchor=a, distance=0.0, task=_encode(anchor)))
        for d in distances:
            for _ in range(10000):
                v = rng.normal(size=2)
                v *= d / np.linalg.norm(v)
                nb = TaskSpec(fam.task, np.add(anchor.source, v), None)
                if _inside(fam, nb):
                    break
            else:
                raise RuntimeError(f"no neighbour at {d} m of anchor {a} inside family {name}")
            fam.check(nb)
            assert abs(nb.distance(anchor) - d) < 1e-9
            rows.append(dict(family=name, anchor=a, distance=float(d), task=_encode(nb)))
    return rows


def run_start(job: dict) -> dict:
    import control

    spec = _decode(job["task"])
    config = configuration(job["family"], spec)
    initial = None if job.get("initial") is None else np.array([float(v) for v in job["initial"].split()])
    res = control.optimize_layout(config, spec.task, initial=initial, seed=job["start"], stream="validation")
    return dict(job, metric=float(res.metric), state=" ".join(repr(float(v)) for v in res.state))


def metric_at(name: str, task_text: str, state_text: str) -> float:
    from control.gbo import LayoutObjective
    from control.robot import Robot

    spec = _decode(task_text)
    robot = Robot(configuration(name, spec))
    state = np.array([float(v) for v in state_text.split()])
    bad = robot.config.violations(state)
    if bad:  # cannot happen for a valid family; the hole's anchor layout may crowd a moved source
        return float("nan")
    return float(LayoutObjective(robot, spec.task).value(state))


def density(name: str) -> list[str]:
    """task_transfer/density.py for a candidate (source positions only: a suppression task)."""
    fam = CANDIDATES[name][0]
    try:
        test = fam.tasks("test")
    except RuntimeError as err:
        lines = [f"{name}: the family cannot draw its task sets: {err}"]
    else:
        near = [fam.nearest(t, "train")[1] for t in test]
        lines = [
            f"{name}: the family's {len(test)} test tasks lie {min(near):.2f}-{max(near):.2f} m (median "
            f"{np.median(near):.2f}) from their nearest of its {fam.count('train')} training tasks "
            f"(separation {fam.separation} m)"
        ]
    rng = np.random.default_rng(1)
    probes = np.array([fam._draw(rng).source for _ in range(100)])
    for n in (16, 64, 256, 1024):
        d = []
        for _ in range(20):
            train = np.array([fam._draw(rng).source for _ in range(n)])
            d.append(np.linalg.norm(probes[:, None] - train[None], axis=-1).min(axis=1))
        d = np.concatenate(d)
        lines.append(f"{name} | {n} | {np.median(d):.2f} | {np.percentile(d, 90):.2f}")
    return lines


def _path(out: Path, job: dict) -> Path:
    kind = "s"
    if job.get("initial") is not None:  # the start layout's checksum: a changed anchor optimum is a new job
        kind = f"{job.get('kind', 'b')}{zlib.crc32(job['initial'].encode()):08x}_"
    return out / "starts" / f"{job['family']}_{job['anchor']:02d}_{job['distance']:.2f}_{kind}{job['start']:02d}.json"


def main(argv=None) -> None:
    from studies.generalization import cached_map

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    size = ap.add_mutually_exclusive_group()
    for p in PRESETS:
        size.add_argument(f"--{p}", dest="preset", action="store_const", const=p)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--candidates", nargs="+", default=["near3"], choices=sorted(CANDIDATES))
    args = ap.parse_args(argv)
    preset = args.preset or "quick"
    cfg = dict(PRESETS[preset], preset=preset, seed=args.seed, candidates=args.candidates, config=BASE)
    cfg["definitions"] = {
        n: dict(
            source_boxes=[list(b) for b in CANDIDATES[n][0].source_boxes],
            center_bounds=list(CANDIDATES[n][1].center_bounds),
            family_validation_accepts=CANDIDATES[n][2],
        )
        for n in args.candidates
    }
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
    dens = ["family | N training tasks | median nearest distance m | 90th percentile (100 probe tasks x 20 draws)"]
    for n in args.candidates:
        dens += density(n)
    (out / "density.txt").write_text("\n".join(dens) + "\n")
    print("\n".join(dens))
    tasks = [r for n in args.candidates for r in tasks_of(n, cfg["anchors"], cfg["distances"], args.seed)]
    pd.DataFrame(tasks).to_csv(out / "tasks.csv", index=False)
    jobs = [dict(t, start=s, initial=None) for t in tasks for s in range(cfg["starts"])]
    cached_map(run_start, jobs, lambda j: _path(out, j), args.workers, "GBO starts")
    done = [json.loads(_path(out, j).read_text()) for j in jobs]
    anchors = {}
    for r in done:
        if r["distance"] == 0.0:
            anchors.setdefault((r["family"], r["anchor"]), []).append(r)
    raw_best = {k: _best(v, -1) for k, v in anchors.items()}
    # an anchor whose starts all missed the corner optimum would count the optimizer's miss as
    # transfer: polish each anchor from each of its neighbours' best layouts too
    own_best = {}
    for r in done:
        if r["distance"] > 0:
            key = (r["family"], r["anchor"], r["distance"])
            own_best[key] = r if key not in own_best or r["metric"] < own_best[key]["metric"] else own_best[key]
    refine = []
    for t in tasks:
        if t["distance"] == 0.0:
            for i, d in enumerate(cfg["distances"]):
                state = own_best[(t["family"], t["anchor"], float(d))]["state"]
                cfg_t = configuration(t["family"], _decode(t["task"]))
                if not cfg_t.violations(np.array([float(v) for v in state.split()])):
                    refine.append(dict(t, start=i, initial=state, kind="r"))
    cached_map(run_start, refine, lambda j: _path(out, j), args.workers, "anchor polish starts")
    for j in refine:
        r = json.loads(_path(out, j).read_text())
        anchors[(r["family"], r["anchor"])].append(r)
    anchor_best = {k: _best(v, -1) for k, v in anchors.items()}
    basin = []
    for t in tasks:
        if t["distance"] > 0:
            state = anchor_best[(t["family"], t["anchor"])]["state"]
            cfg_t = configuration(t["family"], _decode(t["task"]))
            if not cfg_t.violations(np.array([float(v) for v in state.split()])):
                basin.append(dict(t, start=0, initial=state))
    cached_map(run_start, basin, lambda j: _path(out, j), args.workers, "basin starts")
    done += [json.loads(_path(out, j).read_text()) for j in basin]
    rows = []
    for t in tasks:
        if t["distance"] == 0.0:
            continue
        key = (t["family"], t["anchor"], t["distance"])
        own = [r for r in done if (r["family"], r["anchor"], r["distance"]) == key]
        best = _best(own, -1)
        ab = anchor_best[(t["family"], t["anchor"])]
        transferred = metric_at(t["family"], t["task"], ab["state"])
        raw = raw_best[(t["family"], t["anchor"])]
        raw_transferred = metric_at(t["family"], t["task"], raw["state"])
        rows.append(
            dict(
                family=t["family"],
                anchor=t["anchor"],
                distance=t["distance"],
                source=" ".join(f"{v:.3f}" for v in _decode(t["task"]).source),
                anchor_source=" ".join(
                    f"{v:.3f}" for v in _decode(next(a["task"] for a in anchors[(t["family"], t["anchor"])])).source
                ),
                anchor_optimum=ab["metric"],
                anchor_optimum_from=("polish from the neighbour at " + f"{cfg['distances'][ab['start']]} m")
                if ab.get("kind") == "r"
                else f"start {ab['start']}",
                anchor_state=ab["state"],
                optimum=best["metric"],
                optimum_from="anchor" if best.get("initial") else f"start {best['start']}",
                optimum_state=best["state"],
                transferred=transferred,
                ratio=transferred / best["metric"],
                ratio_unpolished=raw_transferred / min(best["metric"], raw_transferred),
            )
        )
    table = pd.DataFrame(rows)
    table.to_csv(out / "transfer.csv", index=False)
    lines = [f"suppression task transfer at commit {commit} ({preset}, seed {args.seed}, configuration {BASE})", ""]
    for n in args.candidates:
        fam, c, valid = CANDIDATES[n]
        g = table[table.family == n]
        lines.append(
            f"{n}: sources in {[list(b) for b in fam.source_boxes]} m, centre bounds {list(c.center_bounds)} m"
            f"{'' if valid else ' (NOT accepted by the family validation: source_reach < 0)'}"
        )
        lines.append("  the neighbour's metric at the anchor's optimum over the neighbour's own optimum")
        lines.append(
            "  distance m | median | min | max | anchors | optimum from the anchor's start | median without the"
            " anchor polish"
        )
        for d, h in g.groupby("distance"):
            r = h.ratio.dropna()
            lines.append(
                f"  {d:10.2f} | {r.median():6.3f} | {r.min():6.3f} | {r.max():6.3f} | {len(r):7d} | "
                f"{int((h.optimum_from == 'anchor').sum()):31d} | {h.ratio_unpolished.median():6.3f}"
            )
        polished = g.drop_duplicates("anchor")
        lines.append(
            f"  anchors whose optimum came from a neighbour's layout: "
            f"{int(polished.anchor_optimum_from.str.startswith('polish').sum())} of {len(polished)}"
        )
        lines.append("")
    lines += ["density (task distance to the nearest training task):"] + dens
    (out / "summary.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    _figure(table, out / "transfer.png")


def _figure(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fams = list(dict.fromkeys(table.family))
    fig, axes = plt.subplots(1, len(fams), figsize=(5.5 * len(fams), 4), squeeze=False)
    for ax, fam in zip(axes[0], fams):
        g = table[table.family == fam]
        for _, h in g.groupby("anchor"):
            ax.plot(h.distance, h.ratio, "o-", color="0.7", lw=0.8)
        med = g.groupby("distance").ratio.median()
        ax.plot(med.index, med.values, "s-", color="C0", lw=2, label="median over anchors")
        ax.axhline(1.0, color="k", lw=0.6)
        ax.axhline(1.3, color="C3", lw=0.6, ls="--", label="1.3")
        ax.set_xlabel("task distance (m)")
        ax.set_ylabel("transfer ratio (lower is better)")
        b = CANDIDATES[fam][1].center_bounds
        ax.set_title(f"{BASE} suppress, {fam} (bounds [{b[0]:g}, {b[1]:g}]^2):\nthe anchor's optimum on its neighbour")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
