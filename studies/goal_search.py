"""Is the learned controller's gap to the optimum the model's or the goal search's?

For every model of a models folder (default the shipped quick models: each configuration, AEM and
NODE, every training seed) and both tasks:

- **the search on the model alone** (:meth:`control.GoalSearch.path`: ``searches`` searches of
  ``samples`` layouts from start layouts ``seed .. seed + layouts - 1`` of ``--stream``, the robot
  placed on each goal at once: no transit, no planner, no FDTD; a proxy of MPC's outcome, 0.76-1.27x
  per cell and model on the shipped models): the T-matrix value of its last layout over the cell's
  reference optimum's (``studies/references/optima_quick.csv``, the best of many GBO starts),
  whether the model ranks the optimum at least level with that layout, and the model's calibration
  (its prediction over the truth) at both;
- **the model's ranking of the optimum** among ``ranking`` feasible layouts uniform in the bounds
  (the same draw for every model of a configuration): the share it predicts better than the optimum
  (0: it ranks the optimum first) beside the truth's share, and the truth at its best-predicted
  layout over the optimum (what any search of that many samples finds through the model).

A diagnosis, not a method: the T-matrix scores what the model chose, it never chooses. Ratios are
ratios of means over training seeds x start layouts with the table's 95 % interval
(:func:`studies.intervals.ratio_interval`). Outputs: ``search.csv`` (one row per configuration, task,
model, training seed and start layout), ``ranking.csv`` (one per configuration, task, model and
training seed), ``goal_search.png``.

    python -m studies goal_search --quick --out results/goal_search     # the shipped models, ~10 min on 2 cores
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from common.provenance import portable

from ._study import Study, check_names, map_tasks, markdown_table, module_main, presets, save_figure
from .intervals import ratio_interval
from .models import SHIPPED, load_models
from .optimum import SHIPPED as SHIPPED_OPTIMA

CONFIGS = ("P1", "P2", "P4", "F2")
TASKS = ("suppress", "focus")
MODELS = ("aem", "node")

# the shipped models, their grid (64 x 64 images at 12 points per wavelength) and the reference optima;
# ranking: the uniform layouts the models rank the optimum among
PRESETS = presets(
    dict(
        configs=list(CONFIGS),
        models=SHIPPED / "quick",
        optima=SHIPPED_OPTIMA,
        image_size=64,
        ppw=12.0,
        layouts=3,
        searches=15,
        samples=256,
        ranking=1024,
    ),
    smoke=dict(configs=["P1"], layouts=1, searches=2, samples=16, ranking=32),
    full=dict(layouts=6, ranking=4096),
)


def _options(ap) -> None:
    ap.add_argument("--models", type=Path, default=None, help="models folder (MANIFEST.json); default the shipped one")
    ap.add_argument("--stream", default="test", help="start layouts' stream: test (reported) or validation (tuning)")


def _configure(cfg: dict, args) -> dict:
    from control.scenarios import check_stream

    check_names(cfg["configs"], CONFIGS, "configuration")
    cfg["models"] = Path(args.models or cfg["models"])
    cfg["stream"] = check_stream(args.stream)
    return dict(cfg, models=str(portable(cfg["models"])), optima=str(portable(cfg["optima"])))


def reference_layout(optima, config: str, task: str) -> np.ndarray:
    """(n,) the layout of a cell's reference optimum, from an ``optima.csv`` (:mod:`studies.optimum`)."""
    from .table1 import reference_row

    return np.array([float(v) for v in str(reference_row(optima, config, task)["state"]).split()])


def search_end(model, robot, task, d0, rng, samples: int, searches: int) -> tuple[np.ndarray, int]:
    """Where ``searches`` goal searches of ``samples`` layouts on ``model`` alone take the robot from
    ``d0`` (:meth:`control.GoalSearch.path`): the last layout and how many searches moved."""
    import torch

    import control

    with torch.no_grad():
        path = control.GoalSearch(samples=samples).path(
            model, task, robot, rng, float(model.reference_energy), d0, searches
        )
    return path[-1], len(path) - 1


def _truth(job) -> dict:
    """The T-matrix steady values of one configuration: at the ranking's uniform layouts and at each
    task's reference optimum."""
    import control
    from control.gbo import LayoutObjective

    config, cfg, seed = job
    robot = control.Robot(config)
    rng = np.random.default_rng([seed, CONFIGS.index(config)])
    samples = control.GoalSearch().layouts(robot, rng, cfg["ranking"])
    out = dict(samples=samples)
    for task in TASKS:
        objective = LayoutObjective(robot, task)
        d_opt = reference_layout(cfg["optima"], config, task)
        out[task] = dict(
            optimum=d_opt, value=objective.value(d_opt), samples=np.array([objective.value(d) for d in samples])
        )
    return out


def _diagnose(job) -> tuple[list, list]:
    """The search and ranking rows of one model."""
    import torch

    import control
    from control.gbo import LayoutObjective
    from learning.checkpoints import load_model

    config, name, k, path, cfg, seed, truth = job
    torch.set_num_threads(1)  # one thread per worker process
    robot = control.Robot(config)
    model = load_model(path, config=config)
    search = control.GoalSearch(samples=cfg["samples"])
    image = {"image": np.zeros((model.spec["frames"], model.spec["image_size"], model.spec["image_size"]), np.float32)}
    searched, ranked = [], []
    for t, task_name in enumerate(TASKS):
        task = control.get_task(task_name)
        objective = LayoutObjective(robot, task_name)
        cell = truth[task_name]
        d_opt, t_opt = cell["optimum"], cell["value"]

        def predicted(states):
            with torch.no_grad():  # the goal search's score: the steady prediction at rest, in Pa^2 m^2
                return search.steady_values(model, image, np.asarray(states), 0.0, task.channel, 1.0, robot)

        for j in range(cfg["layouts"]):
            d0 = robot.config.initial_state(seed + j, cfg["stream"])
            rng = np.random.default_rng([seed + j, k, t])  # the same draws for both models of a seed
            d, moves = search_end(model, robot, task, d0, rng, cfg["samples"], cfg["searches"])
            p_end, p_opt = predicted(np.stack([d, d_opt]))
            t_end = objective.value(d)
            searched.append(
                dict(
                    config=config,
                    task=task_name,
                    model=name,
                    training_seed=k,
                    layout=seed + j,
                    start_over_opt=objective.value(d0) / t_opt,
                    true_over_opt=t_end / t_opt,
                    pred_over_true=p_end / t_end,
                    pred_opt_over_true_opt=p_opt / t_opt,
                    ranks_optimum=bool(task.objective(p_opt) <= task.objective(p_end)),
                    moves=moves,
                )
            )
        p_samples, (p_opt,) = predicted(truth["samples"]), predicted(d_opt[None])

        def lower(v):  # lower is better for both tasks; a non-finite prediction is never the best
            v = np.asarray(v, float)
            return np.where(np.isfinite(v), task.objective(np.nan_to_num(v)), np.inf)

        ranked.append(
            dict(
                config=config,
                task=task_name,
                model=name,
                training_seed=k,
                samples=len(p_samples),
                pred_better_than_opt=float(np.mean(lower(p_samples) < lower(p_opt))),
                true_better_than_opt=float(np.mean(lower(cell["samples"]) < lower(t_opt))),
                true_at_pred_best_over_opt=float(cell["samples"][int(np.argmin(lower(p_samples)))] / t_opt),
                true_best_over_opt=float(cell["samples"][int(np.argmin(lower(cell["samples"])))] / t_opt),
            )
        )
    return searched, ranked


def sensor_dt(config: str, ppw: float) -> float:
    """The FDTD step (s) of the environment of ``config`` at ``ppw`` points per wavelength: what a
    model's dataset must share with it (:func:`studies.models.check_model`), without building one."""
    from control.scenarios import get_configuration
    from scatter.fdtd import Grid

    return Grid.from_world(get_configuration(config).world, points_per_wavelength=ppw).dt


def _run(run) -> pd.DataFrame:
    from control.scenarios import get_configuration

    cfg, out, seed = run.cfg, run.out, run.args.seed
    layouts = {
        c: np.array([get_configuration(c).initial_state(seed + j, cfg["stream"]) for j in range(cfg["layouts"])])
        for c in cfg["configs"]
    }
    paths = load_models(
        cfg["models"],
        cfg["configs"],
        MODELS,
        image_size=cfg["image_size"],
        dt=sensor_dt(cfg["configs"][0], cfg["ppw"]),
        layouts=layouts,
        stream=cfg["stream"],
    )
    parts = out / "parts"
    parts.mkdir(exist_ok=True)
    with run.timed("T-matrix values (s)"):
        truth = {job[0]: v for job, v in map_tasks(_truth, [(c, cfg, seed) for c in cfg["configs"]], run.args.workers)}
    jobs = [
        (config, name, k, str(path), cfg, seed, truth[config])
        for config in cfg["configs"]
        for name in MODELS
        for k, path, _ in paths[(config, name)]
    ]
    part = lambda job: parts / f"{job[0]}_{job[1]}_t{job[2]}.json"  # noqa: E731
    todo = [job for job in jobs if not part(job).exists()]  # a resume runs only what is missing
    with run.timed("searches (s)"):
        for job, (searched, ranked) in map_tasks(_diagnose, todo, run.args.workers):
            tmp = part(job).with_suffix(".tmp")
            tmp.write_text(json.dumps(dict(search=searched, ranking=ranked), default=float))
            tmp.replace(part(job))  # atomic: a killed run leaves whole parts
    found = [json.loads(part(job).read_text()) for job in jobs]
    search = pd.DataFrame([r for f in found for r in f["search"]])
    ranking = pd.DataFrame([r for f in found for r in f["ranking"]])
    search.to_csv(out / "search.csv", index=False)
    ranking.to_csv(out / "ranking.csv", index=False)
    _figure(search, out / "goal_search.png")
    print(run.write_results(stream=cfg["stream"], layouts=cfg["layouts"], ranking=cfg["ranking"]))
    return search


def seed_layout_grid(rows: pd.DataFrame, column: str = "true_over_opt") -> np.ndarray:
    """(training seeds, start layouts) of ``column`` from rows with ``training_seed`` and ``layout``:
    the grid :func:`studies.intervals.ratio_interval` takes."""
    return rows.pivot_table(index="training_seed", columns="layout", values=column).to_numpy()


def _interval(g: pd.DataFrame, column: str):
    """The ratio of means of ``column`` over training seeds x start layouts, with its 95 % interval."""
    return ratio_interval(seed_layout_grid(g, column), 1.0)


def render(page) -> str:
    """The results page of a goal-search folder, from ``search.csv``, ``ranking.csv`` and ``results.json``."""
    meta, search, ranking = page.meta, page.csv("search.csv"), page.csv("ranking.csv")
    keys = ["task", "config", "model"]
    rows = []
    for (task, config, model), g in search.groupby(keys, sort=False):
        rows.append(
            f"{task} | {config} | {model.upper()} | {g.training_seed.nunique()} x {g.layout.nunique()} | "
            f"{_interval(g, 'start_over_opt').ratio:.2f} | {_interval(g, 'true_over_opt').text()} | "
            f"{g.ranks_optimum.mean():.2f} | {g.pred_over_true.mean():.2f} | {g.pred_opt_over_true_opt.mean():.2f} | "
            f"{g.moves.mean():.1f}"
        )
    ranks = []
    for (task, config, model), g in ranking.groupby(keys, sort=False):
        ranks.append(
            f"{task} | {config} | {model.upper()} | {g.pred_better_than_opt.mean():.3f} | "
            f"{g.true_better_than_opt.mean():.3f} | {g.true_at_pred_best_over_opt.mean():.2f} | "
            f"{g.true_best_over_opt.mean():.2f}"
        )
    samples = int(ranking.samples.iloc[0])
    return page.markdown(
        "Goal search on the model alone: the model's gap or the search's",
        page.provenance(
            f" Start layouts {search.layout.min()}-{search.layout.max()} of the `{meta['stream']}` stream; every "
            "value is the T-matrix steady value over the cell's reference optimum (best of many GBO starts; "
            "suppression: above 1 is worse, focusing: below 1 is worse). What is held out is the start: no model's "
            "dataset drew these layouts (checked against each checkpoint's), while the configurations, tasks and "
            "source are those the models were trained in; the T-matrix only scores. Computed from `search.csv` and "
            "`ranking.csv` by `studies.goal_search.render`."
        ),
        "## The search on the model alone",
        "Ratios of means over training seeds x start layouts, 95 % intervals (`studies.intervals`, training "
        "seeds by Student's t, layouts by bootstrap). *Ranks the optimum*: the share of runs whose model predicts "
        "the optimum at least level with where its search ended (1: the search, not the model, stopped short).",
        markdown_table(
            "task | config | model | seeds x layouts | start / optimum | end / optimum | ranks the optimum | "
            "predicted / true at the end | predicted / true at the optimum | moves",
            rows,
        ),
        "## The model's ranking of the optimum",
        f"Among {samples} feasible layouts uniform in the bounds (the same for every model of a configuration); "
        "means over the training seeds. A model that ranks the optimum first predicts no sample better than it (0).",
        markdown_table(
            "task | config | model | samples predicted better | samples truly better | "
            "truth at the model's best sample / optimum | truth's best sample / optimum",
            ranks,
        ),
        "![goal_search](goal_search.png)",
    )


def _figure(search: pd.DataFrame, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for ax, task in zip(axes, TASKS):
        cells = search[search.task == task]
        labels, x = [], 0
        for (config, model), g in cells.groupby(["config", "model"], sort=False):
            iv = _interval(g, "true_over_opt")
            ax.errorbar(
                x, iv.ratio, yerr=[[iv.ratio - iv.low], [iv.high - iv.ratio]], fmt="o" if model == "aem" else "s", ms=5
            )
            labels.append(f"{config}\n{model.upper()}")
            x += 1
        ax.axhline(1.0, color="k", lw=0.8, ls=":")
        ax.set_xticks(range(len(labels)), labels, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("end of the search / optimum (T-matrix)")
        ax.set_title(task)
    save_figure(fig, path, tight=True, dpi=110)


FILES = ("search.csv", "ranking.csv", "goal_search.png")
STUDY = Study(
    "goal_search",
    __doc__,
    PRESETS,
    _run,
    render,
    FILES,
    options=_options,
    configure=_configure,
    overrides=dict(configs="configurations", layouts="start layouts per model and task"),
    workers="processes, each one model at a time (one thread each)",
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
