"""Active rounds: data where the model's own goal search goes, then fine-tuning, screened offline.

For each base model of a models folder (default the shipped quick models: configuration, AEM or
NODE, training seed ``k``), ``rounds`` rounds:

1. ``episodes`` FDTD episodes of the ``goal_path`` data policy (:mod:`learning.generation`) from
   training-stream layouts of family ``2000 + 100 r + k`` (apart from every dataset's), half per
   task: the current model's goal search on the model alone (``searches`` searches of ``samples``
   layouts) gives the layouts it moves through, and the episode travels through them and then about
   the last one (``spread``, share of the bounds' width), holding each 20-40 actions;
2. the current model fine-tuned ``epochs`` epochs at ``lr`` (its own recipe otherwise, from the
   models folder's manifest) on its own data joined with every round's episodes so far
   (``active<r>``); the control fine-tunes as many epochs on its own data alone (``same_data<r>``).

The base model's own data are generated again from its manifest entry (the same generation gives
the same episodes; ``own_episodes`` keeps the first that many of each dataset, as
:func:`learning.first_episodes` would). Every model (the base, each round's and each control's) is
scored by the goal search on the model alone (:meth:`control.GoalSearch.path`, the proxy of MPC's
outcome of :mod:`studies.goal_search`) from start layouts of the ``validation`` stream (the tuning
stream: this study screens changes of the data, it reports no controller): the T-matrix value of
the last layout over the cell's reference optimum. No layout of the data comes from the T-matrix
or GBO: the goal-path episodes go where the model's own search goes, and the T-matrix only scores.
The page pairs each variant with the base
model (same training seed and start layout): ratios of means with the table's 95 % interval
(:func:`studies.intervals.ratio_interval`). Outputs: ``scores.csv`` (one row per configuration,
model, training seed, variant, task and start layout), ``active_rounds.png``.

    python -m studies active_rounds --quick --out results/active_rounds   # P2, 2 training seeds, 2 rounds
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from common.provenance import portable

from ._study import Study, check_names, map_tasks, markdown_table, module_main, presets, save_figure
from .goal_search import reference_layout, search_end, seed_layout_grid, sensor_dt
from .intervals import ratio_interval
from .models import SHIPPED, load_models, recipe
from .optimum import SHIPPED as SHIPPED_OPTIMA

CONFIGS = ("P1", "P2", "P4", "F2")
TASKS = ("suppress", "focus")
#: What a fine-tuning keeps of the base model's window settings, beside its recipe (studies.models.recipe).
RECIPE = ("early_fraction", "cold_fraction", "burn_in")

PRESETS = presets(
    dict(
        configs=["P2"],
        models=["aem", "node"],
        training_seeds=2,
        base=SHIPPED / "quick",
        optima=SHIPPED_OPTIMA,
        rounds=2,
        episodes=16,
        own_episodes=None,
        searches=15,
        samples=256,
        spread=0.05,
        epochs=4,
        lr=1e-3,
        steps_per_epoch=None,
        layouts=6,
    ),
    smoke=dict(
        configs=["P1"],
        models=["aem"],
        training_seeds=1,
        rounds=1,
        episodes=1,
        own_episodes=1,
        searches=2,
        samples=16,
        epochs=1,
        steps_per_epoch=2,
        layouts=1,
    ),
    full=dict(configs=list(CONFIGS), training_seeds=3, layouts=12),
)


def _options(ap) -> None:
    ap.add_argument(
        "--base", type=Path, default=None, help="the round-0 models folder (MANIFEST.json); default the shipped"
    )


def _configure(cfg: dict, args) -> dict:
    check_names(cfg["configs"], CONFIGS, "configuration")
    check_names(cfg["models"], ("aem", "node"), "model")
    cfg["base"] = Path(args.base or cfg["base"])
    return dict(cfg, base=str(portable(cfg["base"])), optima=str(portable(cfg["optima"])))


def _own_specs(entry: dict) -> list[dict]:
    """The specifications of a base model's datasets (its own, then those joined with it)."""
    return [entry["dataset"], *entry.get("joined", [])]


def _own_folder(out: Path, spec: dict) -> Path:
    return out / "data" / spec["config"] / f"{spec['policy']}-seed{spec['seed']}"


def _sensor_grid(spec: dict) -> dict:
    """The generation options a dataset shares with the base model's: its sensor grid and episode length."""
    keys = ("image_size", "frames", "points_per_wavelength", "actions")
    return dict({k: spec[k] for k in keys}, workers=1, progress=False)


def _generate_own(job) -> str:
    """A base model's dataset generated again from its specification (the first ``own`` episodes)."""
    from learning.generation import generate_dataset

    spec, folder, own = job
    generate_dataset(
        spec["config"],
        folder,
        int(spec["episodes"] if own is None else min(own, spec["episodes"])),
        seed=spec["seed"],
        stream=spec["stream"],
        policy=spec["policy"],
        policy_options=spec.get("policy_options"),
        **_sensor_grid(spec),
    )
    return str(folder)


def _chain(job) -> dict:
    """Every round of one base model and its control -> ``{variant: checkpoint}``."""
    import torch

    from learning.generation import generate_dataset
    from learning.training import train

    config, name, k, entry, cfg, out = job
    torch.set_num_threads(1)  # one thread per worker process
    own = [str(_own_folder(out, s)) for s in _own_specs(entry)]
    base = entry["training"]  # the base model's recipe; the fine-tuning's epochs and rate are this study's
    fine = recipe(base) | {key: base[key] for key in RECIPE if key in base}
    fine.update(epochs=cfg["epochs"], lr=cfg["lr"], keep_epochs=False)
    if cfg["steps_per_epoch"]:
        fine["steps_per_epoch"] = cfg["steps_per_epoch"]
    spec = entry["dataset"]
    current = control = cfg["base"] / entry["file"]
    found, data = {"base": str(current)}, list(own)
    for r in range(1, cfg["rounds"] + 1):
        folder = out / "data" / config / name / f"seed{k}" / f"round{r}"
        generate_dataset(
            config,
            folder,
            cfg["episodes"],
            seed=2000 + 100 * r + k,
            stream="train",
            policy="goal_path",
            policy_options=dict(
                model=str(current),
                tasks=list(TASKS),
                searches=cfg["searches"],
                samples=cfg["samples"],
                spread=cfg["spread"],
            ),
            **_sensor_grid(spec),
        )
        data.append(str(folder))
        for label, start, sets in ((f"active{r}", current, list(data)), (f"same_data{r}", control, list(own))):
            run = out / "training" / config / name / f"seed{k}" / label
            train(sets, run, name, seed=k, resume=True, progress=False, threads=1, init_from=str(start), **fine)
            found[label] = str(run / "best.pt")
        current, control = Path(found[f"active{r}"]), Path(found[f"same_data{r}"])
    return found


def _score(job) -> list[dict]:
    """The goal search on one model alone from the validation start layouts, scored by the T-matrix."""
    import torch

    import control
    from control.gbo import LayoutObjective
    from learning.checkpoints import load_model

    config, name, k, variant, path, cfg, seed = job
    torch.set_num_threads(1)
    robot = control.Robot(config)
    model = load_model(path, config=config)
    rows = []
    for t, task_name in enumerate(TASKS):
        task = control.get_task(task_name)
        objective = LayoutObjective(robot, task_name)
        t_opt = objective.value(reference_layout(cfg["optima"], config, task_name))
        for j in range(seed, seed + cfg["layouts"]):
            d0 = robot.config.initial_state(j, "validation")
            rng = np.random.default_rng([j, k, t])  # the same draws for every variant of a seed
            d, moves = search_end(model, robot, task, d0, rng, cfg["samples"], cfg["searches"])
            row = dict(config=config, model=name, training_seed=k, variant=variant, task=task_name, layout=j)
            rows.append(dict(row, true_over_opt=objective.value(d) / t_opt, moves=moves))
    return rows


def _run(run) -> pd.DataFrame:
    from control.scenarios import get_configuration

    cfg, out, workers, seed = run.cfg, run.out, run.args.workers, run.args.seed
    manifest = json.loads((cfg["base"] / "MANIFEST.json").read_text())["models"]
    first = next(e for e in manifest.values() if e.get("config") in cfg["configs"])["dataset"]  # the grid
    dt = sensor_dt(cfg["configs"][0], first["points_per_wavelength"])
    layouts = {
        c: np.array([get_configuration(c).initial_state(seed + j, "validation") for j in range(cfg["layouts"])])
        for c in cfg["configs"]
    }
    base = load_models(
        cfg["base"],
        cfg["configs"],
        cfg["models"],
        image_size=first["image_size"],
        dt=dt,
        training_seeds=cfg["training_seeds"],
        layouts=layouts,
        stream="validation",
    )
    chains = [
        (config, name, k, manifest[f"{config}/{name}/seed{k}"], cfg, out)
        for config in cfg["configs"]
        for name in cfg["models"]
        for k, _, _ in base[(config, name)][: cfg["training_seeds"]]
    ]
    specs = {}
    for chain in chains:  # each dataset once, however many models it trained
        for spec in _own_specs(chain[3]):
            specs[str(_own_folder(out, spec))] = spec
    with run.timed("the base models' own data (s)"):
        jobs = [(spec, Path(folder), cfg["own_episodes"]) for folder, spec in specs.items()]
        for _ in map_tasks(_generate_own, jobs, workers):
            pass
    with run.timed("rounds: data and fine-tuning (s)"):
        found = {job[:3]: variants for job, variants in map_tasks(_chain, chains, workers)}
    parts = out / "scores"
    parts.mkdir(exist_ok=True)
    # in the order of the chains, whatever order they finished in: the same settings, the same files
    jobs = [(*c[:3], variant, path, cfg, seed) for c in chains for variant, path in found[c[:3]].items()]
    part = lambda job: parts / f"{job[0]}_{job[1]}_t{job[2]}_{job[3]}.json"  # noqa: E731
    with run.timed("scores (s)"):
        for job, rows in map_tasks(_score, [job for job in jobs if not part(job).exists()], workers):
            tmp = part(job).with_suffix(".tmp")
            tmp.write_text(json.dumps(rows, default=float))
            tmp.replace(part(job))  # atomic: a killed run leaves whole parts
    scores = pd.DataFrame([r for job in jobs for r in json.loads(part(job).read_text())])
    scores.to_csv(out / "scores.csv", index=False)
    _figure(scores, out / "active_rounds.png")
    print(run.write_results(layouts=cfg["layouts"], rounds=cfg["rounds"]))
    return scores


def _variants(scores: pd.DataFrame) -> list[str]:
    """base, then each round's active and control variants in round order."""
    rounds = sorted({int(v.removeprefix("active")) for v in scores.variant if v.startswith("active")})
    return ["base", *(v for r in rounds for v in (f"active{r}", f"same_data{r}"))]


def render(page) -> str:
    """The results page of an active-rounds folder, from ``scores.csv`` and ``results.json``."""
    scores = page.csv("scores.csv")
    variants = _variants(scores)
    rows = []
    for (config, task, model), g in scores.groupby(["config", "task", "model"], sort=False):
        base = seed_layout_grid(g[g.variant == "base"])
        cells = []
        for v in variants:
            grid = seed_layout_grid(g[g.variant == v])
            mean = ratio_interval(grid, 1.0).ratio
            paired = "" if v == "base" else f"; {ratio_interval(grid, base).text()}"
            cells.append(f"{mean:.2f}{paired}")
        rows.append(f"{config} | {task} | {model.upper()} | {len(base)} x {base.shape[1]} | " + " | ".join(cells))
    return page.markdown(
        "Active rounds: data where the model's goal search goes",
        page.provenance(
            f" {page.meta['rounds']} round(s); every model scored by the goal search on the model alone from "
            f"validation layouts 0-{page.meta['layouts'] - 1}, the T-matrix value of its last layout over the cell's "
            "reference optimum (suppression: above 1 is worse, focusing: below 1 is worse). Computed from "
            "`scores.csv` by `studies.active_rounds.render`."
        ),
        "Each cell: the mean ratio to the optimum over training seeds x layouts; after the semicolon the variant's "
        "ratio of means to the base model's (paired by seed and layout) with its 95 % interval "
        "(`studies.intervals`: training seeds by Student's t, layouts by bootstrap). `active<r>`: fine-tuned on its "
        "own data and rounds 1..r's; `same_data<r>`: the control, as many epochs on its own data alone.",
        markdown_table("config | task | model | seeds x layouts | " + " | ".join(variants), rows),
        "![active_rounds](active_rounds.png)",
    )


def _figure(scores: pd.DataFrame, path: Path) -> None:
    variants = _variants(scores)
    cells = list(scores.groupby(["config", "task", "model"], sort=False))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.2 * len(cells)), 3.4))
    width = 0.8 / len(variants)
    for i, v in enumerate(variants):
        means = [ratio_interval(seed_layout_grid(g[g.variant == v]), 1.0).ratio for _, g in cells]
        ax.bar(np.arange(len(cells)) + i * width, means, width, label=v)
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xticks(np.arange(len(cells)) + 0.4 - width / 2, [f"{c}\n{t}\n{m.upper()}" for (c, t, m), _ in cells])
    ax.set_yscale("log")
    ax.set_ylabel("end of the search / optimum")
    ax.legend(fontsize=7)
    save_figure(fig, path, tight=True, dpi=110)


FILES = ("scores.csv", "active_rounds.png")
STUDY = Study(
    "active_rounds",
    __doc__,
    PRESETS,
    _run,
    render,
    FILES,
    options=_options,
    configure=_configure,
    overrides=dict(
        configs="configurations",
        models="model kinds (aem, node)",
        training_seeds="base models per configuration and kind",
        rounds="rounds of data and fine-tuning",
    ),
    workers="processes (datasets, fine-tuning chains and scores in parallel; one thread each)",
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
