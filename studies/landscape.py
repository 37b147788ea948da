"""How well each learned model knows the steady landscape that MPC's goal search plans on.

For each configuration, task, model and training seed: the first ``layouts`` layouts of the test
stream (uniform and feasible, never drawn by a dataset; ``--stream validation`` for tuning), the
model's predicted steady signal at rest (:meth:`control.GoalSearch.steady_values`: a cold start
past the switch-on, averaged over actions 10-20) against the T-matrix steady value of the same
layout (the GBO objective, ``(1/2) integral |P_sc|^2 dA`` over the task's region). Reported:
Spearman's rank correlation (what the goal search needs: the right order), the same among the
best quarter of the layouts (where the goal search chooses), the slope of log(predicted) against
log(true) (1 for a model that keeps the landscape's contrast; below 1, squeezed), Pearson's
correlation, the median relative error, and the true value at the model's best predicted layout
against the true best and median of the sample. Outputs: ``landscape.csv`` (one row per
config, task, model, training seed), ``summary.csv`` / ``summary.md`` (mean and std over the
training seeds) and ``landscape.png`` (predicted vs true, the first training seed).

    python -m studies landscape --quick --out results/landscape        # shipped models, ~2 min
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy.stats import pearsonr, spearmanr

from ._study import Study, figure, markdown_table, module_main, presets, save_figure
from .models import SHIPPED, load_models
from .report import save_table

# the shipped models and their grid
PRESETS = presets(
    dict(configs=["P1", "P2", "P4", "F2"], layouts=100, models=SHIPPED / "quick", image_size=64, ppw=12.0),
    smoke=dict(configs=["P1"], layouts=6),
    full=dict(layouts=400),
)


def landscape_rows(model, config: str, task: str, layouts: np.ndarray, truth: np.ndarray) -> tuple[dict, np.ndarray]:
    """The row of one model and task, and its predicted values (Pa^2 m^2) at ``layouts``."""
    import control

    robot = control.Robot(config)
    t = control.get_task(task)
    img = np.zeros((model.spec["frames"], model.spec["image_size"], model.spec["image_size"]), np.float32)
    pred = control.GoalSearch().steady_values(model, {"image": img}, layouts, 0.0, t.channel, 1.0, robot)
    pick = int(np.argmin(t.objective(pred)))
    flat = np.ptp(pred) == 0
    best = np.argsort(t.objective(truth))[: max(3, len(truth) // 4)]  # the best quarter of the true values
    positive = (pred > 0) & (truth > 0)
    row = dict(
        config=config,
        task=task,
        model=model.name,
        layouts=len(layouts),
        spearman=np.nan if flat else float(spearmanr(pred, truth).statistic),
        spearman_best_quarter=np.nan
        if np.ptp(pred[best]) == 0
        else float(spearmanr(pred[best], truth[best]).statistic),
        log_slope=float(np.polyfit(np.log(truth[positive]), np.log(pred[positive]), 1)[0])
        if positive.sum() > 2
        else np.nan,
        pearson=np.nan if flat else float(pearsonr(pred, truth).statistic),
        median_relative_error=float(np.median(np.abs(pred - truth) / np.abs(truth))),
        true_at_predicted_best=float(truth[pick]),
        true_best=float(truth[np.argmin(t.objective(truth))]),
        true_median=float(np.median(truth)),
    )
    return row, pred


def _options(ap) -> None:
    ap.add_argument("--models", type=Path, default=None, help="models folder (MANIFEST.json); default the shipped one")
    ap.add_argument("--stream", default="test", help="layout stream: test (reported) or validation (tuning)")


def _configure(cfg: dict, args) -> dict:
    from control.scenarios import check_stream

    cfg["models"] = args.models or cfg["models"]
    return dict(stream=check_stream(args.stream), **dict(cfg, models=str(cfg["models"])))


def _run(run) -> pd.DataFrame:
    import control
    from control.gbo import LayoutObjective
    from control.scenarios import get_configuration
    from learning.checkpoints import load_model

    args, cfg, out, stream = run.args, run.cfg, run.out, run.args.stream
    dt = control.make_env(
        cfg["configs"][0], "suppress", points_per_wavelength=cfg["ppw"], image_size=cfg["image_size"]
    ).grid.dt
    layouts = {
        c: np.array([get_configuration(c).initial_state(args.seed + i, stream) for i in range(cfg["layouts"])])
        for c in cfg["configs"]
    }
    paths = load_models(
        cfg["models"],
        cfg["configs"],
        ["node", "aem"],
        image_size=cfg["image_size"],
        dt=dt,
        layouts=layouts,
        stream=stream,
    )
    rows, points = [], []
    with run.timed("wall (s)"):
        for config in cfg["configs"]:
            robot = control.Robot(config)
            for task in ("suppress", "focus"):
                objective = LayoutObjective(robot, task)
                truth = np.array([objective.value(d) for d in layouts[config]])
                for name in ("node", "aem"):
                    for k, path, _ in paths[(config, name)]:
                        row, pred = landscape_rows(load_model(path, config), config, task, layouts[config], truth)
                        rows.append(dict(row, training_seed=k))
                        if k == paths[(config, name)][0][0]:
                            points.append((config, task, name, truth, pred))
    df = pd.DataFrame(rows)
    df.to_csv(out / "landscape.csv", index=False)
    md = save_table(summarize(df), out, "summary", floatfmt=".3g")
    _figure(points, cfg["configs"], out / "landscape.png")
    run.write_results(stream=stream, layouts=cfg["layouts"])
    print(md)
    return df


METRICS = ("spearman", "spearman_best_quarter", "log_slope", "median_relative_error", "true_at_predicted_best")


def seed_summary(df: pd.DataFrame, by, metrics, **extra) -> pd.DataFrame:
    """Per ``by`` (in the order first seen): the training seeds' count, the mean and sample std
    over them of each of ``metrics`` (``<metric>_mean``, ``<metric>_std``) and the aggregations ``extra``."""
    means, stds = ({f"{m}_{s}": (m, s) for m in metrics} for s in ("mean", "std"))
    return (
        df.groupby(list(by), sort=False)
        .agg(training_seeds=("training_seed", "size"), **means, **stds, **extra)
        .reset_index()
    )


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Mean and sample std over the training seeds of each metric, per config, task and model."""
    return seed_summary(df, ["config", "task", "model"], METRICS, true_best=("true_best", "first"))


def render(page) -> str:
    """The results page of a landscape folder, from ``landscape.csv`` and ``results.json``."""
    meta = page.meta
    fmt = lambda r, m: f"{getattr(r, m + '_mean'):.2f} ± {getattr(r, m + '_std'):.2f}"  # noqa: E731
    return page.markdown(
        "Steady landscape of the learned models",
        page.provenance(
            f" Layouts: the first {meta['layouts']} of the `{meta['stream']}` stream; each model's steady prediction "
            "at rest (what the goal search plans on) against the T-matrix value. Mean ± sample std over the training "
            "seeds; computed from `landscape.csv` by `studies.landscape.render`."
        ),
        markdown_table(
            "task | config | model | seeds | Spearman | Spearman, best quarter | log-log slope | median rel. error | "
            "true value at the pick (Pa² m²) | true best of the sample",
            (
                f"{r.task} | {r.config} | {r.model.upper()} | {r.training_seeds} | {fmt(r, 'spearman')} | "
                f"{fmt(r, 'spearman_best_quarter')} | {fmt(r, 'log_slope')} | {fmt(r, 'median_relative_error')} | "
                f"{r.true_at_predicted_best_mean:.3g} | {r.true_best:.3g}"
                for r in summarize(page.csv("landscape.csv")).itertuples()
            ),
        ),
        figure("landscape.png"),
    )


def _figure(points, configs, path: Path) -> None:
    fig, axes = plt.subplots(2, len(configs), figsize=(3.2 * len(configs), 6.2), squeeze=False)
    for config, task, name, truth, pred in points:
        ax = axes[("suppress", "focus").index(task), configs.index(config)]
        ax.loglog(truth, pred, "o" if name == "aem" else "x", ms=3, alpha=0.7, label=name.upper())
        lim = [min(truth.min(), pred[pred > 0].min(initial=truth.min())), max(truth.max(), pred.max())]
        ax.plot(lim, lim, "k:", lw=0.8)
        ax.set_title(f"{config} {task}", fontsize=9)
        ax.set_xlabel("T-matrix steady value (Pa$^2$ m$^2$)", fontsize=8)
        ax.set_ylabel("model's steady prediction", fontsize=8)
    axes[0, 0].legend(fontsize=8)
    save_figure(fig, path, dpi=110, tight=True)


FILES = ("landscape.csv", "landscape.png")
STUDY = Study("landscape", __doc__, PRESETS, _run, render, FILES, options=_options, configure=_configure)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
