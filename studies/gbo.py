"""GBO ground truth: optimal static layouts on the T-matrix solution, checked in the FDTD.

For each configuration and task: multi-start GBO from the first 12 layouts of the test stream, 100
random feasible static layouts (test-stream layouts 1000, ...) as the baseline (T-matrix metric), the optimum held static for 0.2 s in the
time-domain environment (steady-state metric over 0.10-0.20 s beside the T-matrix prediction), the
TSCS of the optimum and the wall time per optimization.

Writes ``gbo.csv`` / ``.md`` (tidy: config, task, method in {gbo, random_layout}, seed, metric =
T-matrix steady-state metric, plus metric_fdtd, agreement_pct, tscs, wall_s, ...), ``summary.csv`` /
``.md``, and the figures ``layouts.png`` (each best optimum over its field), ``metrics.png`` (random
layouts against GBO starts) and ``convergence.png`` (optimizer records); ``optima.nc``: each best
optimum's layout and scattered field, labelled (:mod:`studies.fields`).

    python -m studies gbo --quick --out results/gbo
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import control
from control.gbo import LayoutObjective
from control.robot import Robot
from control.scenarios import WORLD

from ._study import Study, figure, markdown_table, module_main, presets, save_figure
from .report import save_table

# configurations, GBO starts, random layouts, which optima go to the FDTD, its resolution
PRESETS = presets(
    dict(configs=["P1", "P2", "P4", "F2"], starts=12, random_layouts=100, fdtd="best", ppw=20.0),
    smoke=dict(configs=["P1"], starts=2, random_layouts=5, ppw=8.0),
    full=dict(configs=["P1", "P2", "P4", "F2", "R"], fdtd="all"),
)
TASK_NAMES = ("suppress", "focus")
RANDOM_SEED_OFFSET = 1000  # random baseline layouts are test layouts 1000.. (the GBO starts use 0..11)


def _cell(config: str, task: str, cfg: dict, jobs: int, seed: int) -> tuple[pd.DataFrame, list]:
    t = control.get_task(task)
    robot = Robot(config)
    start = time.perf_counter()
    results = control.optimize_layouts(config, task, seeds=range(seed, seed + cfg["starts"]), n_jobs=jobs)
    batch = time.perf_counter() - start
    rows = [dict(r.row(), multistart_wall_s=batch) for r in results]
    objective = LayoutObjective(robot, task)
    for i in range(cfg["random_layouts"]):
        s = RANDOM_SEED_OFFSET + seed + i
        rows.append(
            {
                "config": config,
                "task": task,
                "method": "random_layout",
                "seed": s,
                "metric": objective.value(robot.config.initial_state(s)),
            }
        )
    df = pd.DataFrame(rows)
    gbo = df[df.method == "gbo"]
    best = gbo.index[np.argmin([t.objective(v) for v in gbo.metric])]
    check = list(gbo.index) if cfg["fdtd"] == "all" else [best]
    env = control.make_env(config, task, points_per_wavelength=cfg["ppw"])
    for idx in check:
        state = np.array([float(v) for v in df.at[idx, "state"].split()])
        ro = control.evaluate(
            env, control.StaticPolicy(env.action_space), run=int(df.at[idx, "seed"]), initial_state=state, method="gbo"
        )
        df.loc[idx, "metric_fdtd"] = ro.row["metric"]
        df.loc[idx, "agreement_pct"] = 100.0 * abs(ro.row["metric"] - df.at[idx, "metric"]) / abs(df.at[idx, "metric"])
        df.loc[idx, "fdtd_wall_s"] = ro.row["wall_s"]
    df["best"] = df.index == best
    return df, results


def _summary(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (config, task), g in df.groupby(["config", "task"], sort=False):
        t = control.get_task(task)
        gbo, rnd = g[g.method == "gbo"], g[g.method == "random_layout"]
        pick = (lambda s: s.min()) if t.sense < 0 else (lambda s: s.max())
        best = gbo[gbo.best].iloc[0]
        rows.append(
            {
                "config": config,
                "task": task,
                "random_mean": rnd.metric.mean(),
                "random_best": pick(rnd.metric),
                "gbo_best": best.metric,
                "gbo_mean": gbo.metric.mean(),
                "gbo_std": gbo.metric.std(ddof=0),
                "gbo_beats_random": bool(t.objective(best.metric) < t.objective(pick(rnd.metric))),
                "fdtd_best": best.get("metric_fdtd", np.nan),
                "agreement_pct": gbo["agreement_pct"].max(),
                "tscs_best": best.tscs,
                "wall_s_per_start": gbo.wall_s.mean(),
                "wall_s_multistart": gbo.multistart_wall_s.iloc[0],
                "starts": len(gbo),
            }
        )
    return pd.DataFrame(rows)


def _layouts_figure(df: pd.DataFrame, out: Path) -> None:
    import scatter

    best = df[(df.method == "gbo") & df.best]
    n = len(best)
    cols = min(4, n)
    rows_ = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows_, cols, figsize=(3.4 * cols, 3.2 * rows_), squeeze=False)
    x = np.linspace(-WORLD.half_width, WORLD.half_width, 161)
    xx, yy = np.meshgrid(x, x)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    maps, layouts, cases = [], [], []
    for ax, (_, r) in zip(axes.ravel(), best.iterrows()):
        robot = Robot(r.config)
        cyl = robot.cylinders(np.array([float(v) for v in r.state.split()]))
        sol = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
        field = np.full(len(pts), np.nan, dtype=complex)
        fluid = cyl.containing(pts) < 0
        field[fluid] = sol.scattered(pts[fluid])
        maps.append(field.reshape(xx.shape))
        layouts.append(cyl)
        cases.append(f"{r.config} {r.task}")
        im = ax.pcolormesh(x, x, np.abs(maps[-1]), shading="auto", cmap="magma", vmin=0)
        for c, a in zip(cyl.centers, cyl.radii):
            ax.add_patch(plt.Circle(c, a, fill=False, color="c", lw=1))
        ax.plot(*WORLD.source_position, "w*", ms=8)
        if r.task == "focus":
            ax.add_patch(plt.Rectangle((0, 0), WORLD.half_width, WORLD.half_width, fill=False, ls="--", color="w"))
        ax.set_title(f"{r.config} {r.task}: {r.metric:.3g} Pa$^2$m$^2$", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(im, ax=ax, fraction=0.046, label="|P_sc| (Pa)")
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    save_figure(fig, out / "layouts.png", dpi=110, tight=True)
    from .fields import field_dataset, write_fields

    ds = field_dataset(
        x,
        x,
        {"p_sc": np.stack(maps)},
        layouts,
        world=WORLD,
        case=cases,
        description="the best GBO optimum of each cell (config and task): its layout and T-matrix scattered pressure, "
        "NaN inside the cylinders",
    )
    write_fields(ds, out / "optima.nc")


def _metrics_figure(df: pd.DataFrame, out: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, task in zip(axes, TASK_NAMES):
        g = df[df.task == task]
        configs = list(dict.fromkeys(g.config))
        for i, c in enumerate(configs):
            rnd = g[(g.config == c) & (g.method == "random_layout")].metric
            gbo = g[(g.config == c) & (g.method == "gbo")].metric
            ax.scatter(
                np.full(len(rnd), i - 0.15) + 0.05 * np.random.default_rng(0).standard_normal(len(rnd)),
                rnd,
                s=6,
                c="0.6",
                label="random layouts" if i == 0 else None,
            )
            ax.scatter(
                np.full(len(gbo), i + 0.15), gbo, s=14, c="C3", marker="D", label="GBO starts" if i == 0 else None
            )
        ax.set_xticks(range(len(configs)), configs)
        ax.set_yscale("log")
        ax.set_ylabel("steady-state metric (Pa$^2$ m$^2$)")
        ax.set_title(f"{task}: {'lower' if task == 'suppress' else 'higher'} is better")
        ax.legend(fontsize=8)
    save_figure(fig, out / "metrics.png", dpi=110, tight=True)


def _convergence_figure(records: dict, out: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    for ax, task in zip(axes, TASK_NAMES):
        for (config, t), rec in records.items():
            if t == task:
                ax.plot(rec.iteration, rec.metric, label=config)
        ax.set_xlabel("SLSQP iteration")
        ax.set_ylabel("T-matrix metric (Pa$^2$ m$^2$)")
        ax.set_title(f"{task}: best start")
        ax.legend(fontsize=8)
    save_figure(fig, out / "convergence.png", dpi=110, tight=True)


def _options(ap) -> None:
    ap.add_argument("--jobs", type=int, default=None, help="deprecated: --workers, as every other study says")


def _configure(cfg: dict, args) -> None:
    if args.jobs is not None:
        print("--jobs is deprecated: use --workers", file=sys.stderr)
        args.workers = args.jobs


def _run(run) -> pd.DataFrame:
    args, cfg, out = run.args, run.cfg, run.out
    parts = out / "parts"
    parts.mkdir(exist_ok=True)
    frames, records = [], {}
    for config in cfg["configs"]:
        for task in TASK_NAMES:
            path = parts / f"{config}_{task}.csv"
            if path.exists():  # finished in an earlier (interrupted) run
                df = pd.read_csv(path)
            else:
                df, results = _cell(config, task, cfg, args.workers, args.seed)
                best = int(np.flatnonzero(df[df.method == "gbo"].best)[0])
                results[best].record.to_csv(parts / f"{config}_{task}_record.csv", index=False)
                df.to_csv(path.with_suffix(".tmp"), index=False)
                os.replace(path.with_suffix(".tmp"), path)
            frames.append(df)
            rec = parts / f"{config}_{task}_record.csv"
            if rec.exists():
                records[(config, task)] = pd.read_csv(rec)
            print(f"{config} {task}: done", flush=True)
    df = pd.concat(frames, ignore_index=True)
    df.to_csv(out / "runs.csv", index=False)
    save_table(df.drop(columns=["best"]), out, "gbo")
    summary = _summary(df)
    md = save_table(summary, out, "summary")
    _layouts_figure(df, out)
    _metrics_figure(df, out)
    _convergence_figure(records, out)
    run.write_results(**{k: cfg[k] for k in ("starts", "random_layouts", "ppw", "fdtd")})
    print(md)
    return summary


def render(page) -> str:
    """The results page of a GBO folder, from ``runs.csv`` and ``results.json``."""
    meta = page.meta
    return page.markdown(
        "GBO: the T-matrix optimum, checked in the FDTD",
        page.provenance(
            f" {meta['starts']} GBO starts per cell from test-stream layouts 0, 1, ...; "
            f"{meta['random_layouts']} random feasible static layouts (test-stream layouts 1000, ...) as the baseline; "
            f"the best optimum held static for 0.2 s in the FDTD at {meta['ppw']:g} points per wavelength "
            f"({'every start' if meta['fdtd'] == 'all' else 'the best start'}). Steady-state metrics in Pa² m² (the "
            "incident amplitude is 1 Pa at the origin); computed from `runs.csv` by `studies.gbo.render`."
        ),
        markdown_table(
            "config | task | random layouts: mean / best | GBO best | GBO mean ± std | FDTD, best held 0.2 s | "
            "FDTD vs T-matrix (worst checked) | TSCS of best (m) | s per start | GBO beats the best random layout",
            (
                f"{r.config} | {r.task} | {r.random_mean:.3g} / {r.random_best:.3g} | {r.gbo_best:.3g} | "
                f"{r.gbo_mean:.3g} ± {r.gbo_std:.2g} | {r.fdtd_best:.3g} | {r.agreement_pct:.2f} % | {r.tscs_best:.3g} | "
                f"{r.wall_s_per_start:.2f} | {'yes' if r.gbo_beats_random else '**no**'}"
                for r in _summary(page.csv("runs.csv")).itertuples()
            ),
        ),
        figure("layouts.png"),
        figure("metrics.png"),
    )


STUDY = Study(
    "gbo",
    __doc__,
    PRESETS,
    _run,
    render,
    ("runs.csv", "layouts.png", "metrics.png"),
    options=_options,
    configure=_configure,
    overrides=dict(configs="override the preset's configurations"),
    workers="parallel GBO starts (joblib)",
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
