"""The reference optimum of each cell: the best of many GBO starts, cached, checked in the FDTD.

The comparison table's ratios ``method / optimum`` need a reference a controller cannot beat by much.
The task is fixed, so every start of a cell shares one optimum (test layouts hold out *starts*, not
answers), and the landscape is multimodal: one SLSQP start finds the global valley of P4
suppression rarely. This study runs GBO (:func:`control.optimize_layout`) from ``starts`` layouts of
the test stream (0, 1, ...; the table's single-start GBO uses the first 12 of them) and, with
``--seed-layouts``, from layouts any other method reached (a CSV with ``config``, ``task`` and
``state`` columns, e.g. a table's or a descent dataset's best layouts), and records per cell:

- the best T-matrix value and its layout, and which start reached it;
- how many starts end within 5 % of it (the basin's share), and the best of the first 12 starts
  (the reference the table used before, for the ratio between the two);
- the best layout held static in the FDTD at the table's resolution (the table measures every
  method there): its steady metric over 0.10-0.20 s.

Outputs: ``runs/`` (one file per start: resumable), ``starts.csv`` (one row per start), ``optima.csv``
(one row per cell: the reference ``studies.table1`` reads), ``results.md``.

    python -m studies optimum --quick --out results/optimum      # 48 starts per cell, minutes on 2 cores
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from ._study import Study, check_names, map_tasks, markdown_table, module_main, presets, save_figure

CONFIGS = ("P1", "P2", "P4", "F2")
TASK_NAMES = ("focus", "suppress")
PRESETS = presets(
    dict(configs=list(CONFIGS), tasks=list(TASK_NAMES), starts=48, first=12, ppw=12.0, image_size=64, actions=200),
    smoke=dict(configs=["P1"], starts=3, first=2, ppw=8.0, image_size=16, actions=12),
    full=dict(starts=96, ppw=20.0, image_size=128),
)
#: A start ends in the optimum's basin when its value is within this share of the best.
WITHIN = 0.05
#: The shipped reference of the quick table (``studies.table1``'s default), from a run of this study.
SHIPPED = Path(__file__).resolve().parent / "references" / "optima_quick.csv"


def seed_layouts(paths, configs) -> list[dict]:
    """The extra starts of ``paths`` (CSVs with config, task, state: space-separated floats), each
    checked feasible for its configuration."""
    from control.scenarios import get_configuration

    out = []
    for path in paths:
        df = pd.read_csv(path)
        missing = {"config", "task", "state"} - set(df.columns)
        if missing:
            raise ValueError(f"{path} lacks the columns {sorted(missing)}; seed layouts need config, task and state")
        df = df[df.config.isin(configs) & df.state.notna()]
        for i, r in enumerate(df.itertuples()):
            d = np.array([float(v) for v in str(r.state).split()])
            bad = (
                get_configuration(r.config).violations(d)
                if d.size == get_configuration(r.config).state_size
                else [f"{d.size} state components, {get_configuration(r.config).state_size} expected"]
            )
            if bad:
                raise ValueError(f"{path} row {i}: the {r.config} layout is infeasible: " + "; ".join(bad))
            out.append(dict(config=r.config, task=r.task, state=d, source=f"{Path(path).name}:{i}"))
    return out


def _run_path(out: Path, job: dict) -> Path:
    return out / "runs" / f"{job['config']}_{job['task']}_{job['kind']}_{job['index']:03d}.json"


def run_start(job: dict) -> dict:
    """One GBO start: from test layout ``index`` or from the given ``initial`` layout."""
    import control

    initial = None if job["kind"] == "test" else np.asarray(job["initial"], float)
    res = control.optimize_layout(job["config"], job["task"], initial=initial, seed=job["index"], stream="test")
    return dict(
        config=job["config"],
        task=job["task"],
        kind=job["kind"],
        index=job["index"],
        source=job.get("source", f"test layout {job['index']}"),
        initial_metric=res.initial_metric,
        metric_tmatrix=res.metric,
        success=bool(res.success),
        evaluations=res.evaluations,
        wall_s=res.wall_s,
        initial_state=_encoded(res.initial_state),
        state=" ".join(repr(float(v)) for v in res.state),
    )


def _encoded(d) -> str:
    return " ".join(repr(float(v)) for v in d)


def _finished(out: Path, job: dict) -> bool:
    """A start is reused on resume only if its file exists and, for a seeded start, began from the
    job's layout (a seed file edited or reordered between runs names other layouts by position)."""
    path = _run_path(out, job)
    if not path.exists():
        return False
    if job["kind"] == "test":
        return True
    return json.loads(path.read_text()).get("initial_state") == _encoded(job["initial"])


def _execute(out: Path, jobs: list, workers: int) -> None:
    from common.progress import progress_bar

    todo = [j for j in jobs if not _finished(out, j)]
    bar = progress_bar(bool(todo), len(todo), "GBO starts", "start")
    for job, row in map_tasks(run_start, todo, workers):
        path = _run_path(out, job)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(row))
        os.replace(tmp, path)
        bar.update(1)
    bar.close()


def optima(starts: pd.DataFrame, first: int) -> pd.DataFrame:
    """One row per cell: the best start, the starts within ``WITHIN`` of it, the best of the first
    ``first`` test starts."""
    import control

    rows = []
    for (config, task), g in starts.groupby(["config", "task"], sort=True):
        sense = control.get_task(task).sense
        score = -sense * g.metric_tmatrix  # lower is better
        best = g.loc[score.idxmin()]
        within = (np.abs(g.metric_tmatrix - best.metric_tmatrix) <= WITHIN * abs(best.metric_tmatrix)).sum()
        early = g[(g.kind == "test") & (g["index"] < first)]
        early_best = early.metric_tmatrix.min() if sense < 0 else early.metric_tmatrix.max()
        rows.append(
            dict(
                config=config,
                task=task,
                metric_tmatrix=float(best.metric_tmatrix),
                state=best.state,
                best_start=f"{best.kind} {int(best['index'])}",
                starts=len(g),
                seeded=int((g.kind == "seeded").sum()),
                within_5pct=int(within),
                first_starts=len(early),
                first_best_tmatrix=float(early_best),
            )
        )
    return pd.DataFrame(rows)


def _fdtd(config: str, task: str, state, cfg: dict) -> float:
    """The steady metric of ``state`` held static in the FDTD at the table's resolution."""
    import control

    env = control.make_env(
        config, task, points_per_wavelength=cfg["ppw"], image_size=cfg["image_size"], episode_actions=cfg["actions"]
    )
    window = (0.5 * cfg["actions"] * env.interval, cfg["actions"] * env.interval)
    ro = control.evaluate(env, control.StaticPolicy(env.action_space), 0, initial_state=state, window=window)
    return float(ro.row["metric"])


def starts_figure(starts: pd.DataFrame, path: Path) -> None:
    """Each cell's starts, sorted from the best: value over the best (suppress, log scale) or the
    best over the value (focus), the 5 % band shaded, seeded starts marked."""
    import matplotlib.pyplot as plt

    import control

    cells = sorted(starts.groupby(["config", "task"]).groups)
    fig, axes = plt.subplots(2, (len(cells) + 1) // 2, figsize=(3.2 * ((len(cells) + 1) // 2), 6), squeeze=False)
    for ax, (config, task) in zip(axes.T.ravel(), cells):
        g = starts[(starts.config == config) & (starts.task == task)]
        sense = control.get_task(task).sense
        v = g.metric_tmatrix.to_numpy()
        best = v.min() if sense < 0 else v.max()
        ratio = v / best if sense < 0 else best / v
        order = np.argsort(ratio)
        seeded = (g.kind == "seeded").to_numpy()[order]
        x = np.arange(1, len(v) + 1)
        ax.axhspan(1.0, 1.0 + WITHIN, color="g", alpha=0.2)
        ax.semilogy(x[~seeded], ratio[order][~seeded], "k.", ms=3, label="test-layout start")
        ax.semilogy(x[seeded], ratio[order][seeded], "r^", ms=5, label="seeded start")
        ax.set_title(f"{config} {task}", fontsize=9)
        ax.set_xlabel("starts, best first", fontsize=8)
        ax.set_ylabel("best / value" if sense > 0 else "value / best", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    for ax in axes.ravel()[len(cells) :]:
        ax.axis("off")
    save_figure(fig, path, dpi=100, tight=True)


def render(page) -> str:
    """The results page, from ``optima.csv``, ``starts.csv`` and ``results.json``."""
    meta = page.meta
    return page.markdown(
        "The reference optimum",
        page.provenance(),
        f"GBO (SLSQP on the T-matrix solution with exact gradients) from {meta.get('starts')} layouts of the test "
        f"stream per cell and {meta.get('seed_files', 0)} file(s) of seeded layouts. The task is fixed, so every "
        "start of a cell shares one optimum: the comparison's test layouts hold out starts, not answers. "
        f"*Within 5 %*: the starts whose value lies within 5 % of the best (the global basin's share); *best of "
        f"the first {meta.get('first')}*: the reference the table used before. FDTD: the best layout held static "
        "at the table's resolution, its steady metric over 0.10-0.20 s. Energies in Pa² m².",
        markdown_table(
            "config | task | best (T-matrix) | FDTD | starts | within 5 % | best start | best of the first "
            f"{meta.get('first')} | first / best",
            (
                f"{r.config} | {r.task} | {r.metric_tmatrix:.4g} | {r.metric_fdtd:.4g} | {r.starts} | {r.within_5pct} | "
                f"{r.best_start} | {r.first_best_tmatrix:.4g} | {r.first_best_tmatrix / r.metric_tmatrix:.2f}"
                for r in page.csv("optima.csv").itertuples()
            ),
        ),
        "Suppression: a *first / best* above 1 is a reference that was too high (ratios against it too kind); "
        "focus: below 1. The layouts are in `optima.csv`, every start in `starts.csv` (its GBO runs took "
        f"{page.csv('starts.csv').wall_s.sum() / 60:.0f} min of one worker in all); `starts.png` "
        "shows each cell's starts against the best, the 5 % band shaded.",
    )


def _options(ap) -> None:
    ap.add_argument(
        "--seed-layouts", nargs="*", type=Path, default=[], help="CSVs of further starts (config, task, state)"
    )


def _configure(cfg: dict, args) -> None:
    check_names(cfg["configs"], CONFIGS, "configuration")
    check_names(cfg["tasks"], TASK_NAMES, "task")
    if cfg["starts"] < cfg["first"]:
        raise ValueError(
            f"--starts must be at least the first {cfg['first']} test layouts the table used; got {cfg['starts']}"
        )
    seed_layouts(args.seed_layouts, cfg["configs"])  # each checked feasible, before the output folder is written
    cfg["seed_layouts"] = [str(p) for p in args.seed_layouts]


def _run(run) -> pd.DataFrame:
    args, cfg, out = run.args, run.cfg, run.out
    configs, tasks, starts = cfg["configs"], cfg["tasks"], cfg["starts"]
    seeded = seed_layouts(args.seed_layouts, configs)
    (out / "runs").mkdir(exist_ok=True)
    jobs = [dict(config=c, task=t, kind="test", index=i) for c in configs for t in tasks for i in range(starts)]
    per_cell: dict = {}
    for s in seeded:
        if s["task"] in tasks:
            k = per_cell.setdefault((s["config"], s["task"]), 0)
            per_cell[s["config"], s["task"]] = k + 1
            job = dict(config=s["config"], task=s["task"], kind="seeded", index=k)
            jobs.append(dict(job, initial=s["state"].tolist(), source=s["source"]))
    jobs.sort(key=lambda j: {"P4": 0, "P2": 1, "F2": 2}.get(j["config"], 3))  # longest first
    _execute(out, jobs, args.workers)
    runs = pd.DataFrame([json.loads(_run_path(out, j).read_text()) for j in jobs])
    runs = runs.sort_values(["config", "task", "kind", "index"]).reset_index(drop=True)
    runs.to_csv(out / "starts.csv", index=False)
    starts_figure(runs, out / "starts.png")
    table = optima(runs, cfg["first"])
    table["metric_fdtd"] = [
        _fdtd(r.config, r.task, np.array([float(v) for v in r.state.split()]), cfg) for r in table.itertuples()
    ]
    table.to_csv(out / "optima.csv", index=False)
    run.write_results(starts=starts, first=cfg["first"], seed_files=len(args.seed_layouts), workers=args.workers)
    print(table.drop(columns="state").to_string(index=False))
    return table


STUDY = Study(
    "optimum",
    __doc__,
    PRESETS,
    _run,
    render,
    ("optima.csv", "starts.csv", "starts.png"),
    options=_options,
    configure=_configure,
    overrides=dict(
        configs=f"subset of {list(CONFIGS)}",
        tasks=f"subset of {list(TASK_NAMES)}",
        starts="GBO starts per cell from test layouts 0..N-1",
    ),
    workers="parallel GBO starts (joblib)",
    # each start's run file is keyed by its cell and index (a seeded one also checks its layout), and the
    # page holds the starts this run asks for: a resume may ask for more, or for other cells or seeds
    resumable=("configs", "tasks", "starts", "seed_layouts"),
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
