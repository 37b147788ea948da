"""The comparison table (paper Table I): random, NODE-MPC, AEM-MPC and GBO, on held-out layouts.

Protocol (docs/scenarios.md): for each configuration and task, runs i = 0, 1, ... of 200 actions from
the i-th layout of the test stream (which no dataset draws from), the source fixed at (-10, 0),
for each method:

- ``random``: actions uniform in the box from the test stream's policy draws (never a dataset
  episode's), projected onto the feasible set by the environment;
- ``node`` / ``aem``: receding-horizon random-shooting MPC (:class:`control.RandomShootingMPC`)
  over **every** trained NODE / AEM model of the configuration (one per training seed; paper
  Eq. 12; 256 candidates, 5 actions, and a terminal tail of actions at rest, see
  :mod:`control.mpc`), with the goal search of :mod:`control.goal` (every 10 actions, the model's
  steady response at 256 sampled layouts picks a goal to travel to; the same for both models);
- ``gbo``: the T-matrix optimum from the same initial layout (:func:`control.optimize_layout`, one
  start), held static in the time-domain simulation;
- ``optimum``: the reference optimum of the cell (:mod:`studies.optimum`: the best of at least 48
  GBO starts and of the seeded layouts, read from ``--optimum-reference``, by default the shipped
  ``studies/references/optima_quick.csv``), held static the same way: the reference a controller
  cannot beat by much; without a reference (the smoke preset, or ``--optimum-reference none``) the
  best of ``optimum_starts`` GBO starts (test layouts 0, 1, ...), once per cell. The task is fixed,
  so every start of a cell shares this one optimum: the test layouts hold out starts, not answers.

A model whose dataset overlaps the evaluation's layouts is refused (:func:`studies.models.check_held_out`).
The metric of a run is the steady-state mean of the task's signal over 0.10-0.20 s (the second
half of the run), measured in the FDTD for every method. Outputs: ``table1.csv`` (tidy, one row
per run: config, task, method, training_seed, seed, metric, ...), ``summary.csv`` (mean, std,
spread over training seeds, ratios to random, GBO and the optimum per cell), ``comparison.csv``
(AEM-MPC against NODE-MPC, paired, with a 95 % interval over layouts and training seeds), ``goals.csv`` / ``goals.md``,
``results.md`` (the results page, with commit and date; ``results.json`` its provenance),
``table1.md`` / ``table1.tex``, ``fig4.png`` (F2: mean +- 0.5 std of the focused and suppressed
energy over time), ``timeseries.png`` (every configuration), ``control.gif`` (an AEM-MPC run beside
a random one) and ``runs/`` (one file per run: resumable).

    python -m studies table1 --quick --out results/table1      # shipped models, < 20 min on 2 cores
    python -m studies table1 --quick --seeds 12 --out results/table1_12   # the protocol's 12 runs
    python -m studies table1 --full --out results/table1-full [--scheduler ADDRESS]   # hours
"""

from __future__ import annotations

import json
import os
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from control.goal import SCORES
from learning.model import DEFAULT_ROBOT_ENCODER

from ._study import Study, check_names, map_tasks, module_main, presets, save_figure
from .models import SHIPPED, file_sha256, load_models, train_models
from .optimum import SHIPPED as REFERENCE
from .report import provenance, write_results
from .table1_report import (
    animation,
    compare,
    goal_table,
    goals,
    latex_table,
    paper_table,
    results_page,
    summarize,
    timeseries_figure,
)

METHODS = ("random", "node", "aem", "gbo", "optimum")
CONFIGS = ("P1", "P2", "P4", "F2")
TASK_NAMES = ("focus", "suppress")
LEARNED = ("node", "aem")

GOALS = dict(samples=256, every=10, settle=20, score_from=10)  # the MPC's goal search (control.goal)
#: The planners of the quick / full and the smoke tables (also the ablation's on-policy round's).
QUICK_MPC = dict(horizon=5, tail=15, candidates=256, beta=0.05, goals=GOALS)
SMOKE_MPC = dict(horizon=2, tail=2, candidates=16, beta=0.05, goals=dict(samples=8, every=5, settle=4, score_from=2))
_TRAINING = dict(
    preset="cpu",
    horizon=20,
    epochs=10,
    steps_per_epoch=100,
    batch=16,
    lr=3e-3,
    robot_encoder=DEFAULT_ROBOT_ENCODER,  # "pairs": its choice and why live in learning.model
    log_weight=0.1,
)
#: The quick models' shared descent set (:class:`control.DescentPolicy`): 8 chains of held layouts per
#: configuration, steered by the FDTD's measured steady signal alone (docs/experiments/descent), joined to
#: each training seed's own travel-hold set.
DESCENT = dict(episodes=192, seed=100, chains=8, tasks=["suppress", "focus"])
_QUICK = dict(
    configs=list(CONFIGS),
    tasks=list(TASK_NAMES),
    methods=list(METHODS),
    seeds=1,
    training_seeds=3,
    optimum_starts=12,
    actions=200,
    ppw=12.0,
    image_size=64,
    models=SHIPPED / "quick",
    optimum_reference=str(REFERENCE),
    animate="F2",
    data=dict(episodes=48, actions=200, policy="travel_hold", descent=DESCENT),
    mpc=QUICK_MPC,
    training=_TRAINING,
)
#: The quick preset, and the others as its overrides.
PRESETS = presets(
    _QUICK,
    smoke=dict(
        configs=["P1"], training_seeds=2, optimum_starts=2, optimum_reference=None, actions=12, ppw=8.0, image_size=16,
        models=None, animate="P1", data=dict(episodes=2, actions=12, policy="travel_hold"), mpc=SMOKE_MPC,
        training=dict(_TRAINING, horizon=4, epochs=1, steps_per_epoch=2, batch=4),
    ),
    full=dict(
        seeds=12, ppw=20.0, image_size=128, models=None,
        data=dict(episodes=400, actions=200, policy="travel_hold", descent=DESCENT),
        training=dict(_TRAINING, preset="paper", epochs=40, steps_per_epoch=400, batch=32, lr=1e-3),
    ),
)  # fmt: skip
FRAME_EVERY = 4  # actions between animation frames


def result_files(meta: dict) -> tuple[str, ...]:
    """The files the page is rendered from, and its figures (what ``studies publish`` copies); a
    re-based table (``--rebase``) keeps its source's runs as rows only: no time series, no figures."""
    return ("table1.csv", "ratios.png") if meta.get("rebased") else ("table1.csv", "fig4.png", "timeseries.png")


def render(page) -> str:
    """The results page of a table's output folder, from ``table1.csv`` and ``results.json``."""
    return results_page(page.csv("table1.csv"), page.meta)


def optimum_layout(source, config: str, task: str) -> np.ndarray:
    """(n,) the GBO optimum's layout of a cell (best of the optimum starts), read from a table run:
    ``source`` is its ``table1.csv`` (the ``optimum`` row) or its ``runs/`` folder (run 0's
    optimum file; the optimum does not depend on the run's start)."""
    source = Path(source)
    if source.suffix == ".csv":
        t = pd.read_csv(source)
        states = t[(t.config == config) & (t.task == task) & (t.method == "optimum")].state
        if len(states) != 1:
            raise ValueError(
                f"{source} holds {len(states)} optimum rows of {config} {task}; a table run holds one per cell"
            )
        state = states.iloc[0]
    else:
        job = dict(config=config, task=task, method="optimum", seed=0)
        state = json.loads((source / _run_path(Path(), job).name).read_text())["row"]["state"]
    return np.array([float(v) for v in state.split()])


def reference_row(path, config: str, task: str) -> dict:
    """The reference optimum of a cell: its row of an ``optima.csv`` (:mod:`studies.optimum`)."""
    ref = pd.read_csv(path)
    rows = ref[(ref.config == config) & (ref.task == task)]
    if len(rows) != 1:
        raise ValueError(
            f"{path} holds {len(rows)} rows of {config} {task}; a reference optimum has one per cell "
            "(run `python -m studies optimum` for the cell)"
        )
    return rows.iloc[0].to_dict()


# -- one run (in a worker process) ------------------------------------------------------------------
@lru_cache(maxsize=4)
def _model(path: str, device: str, sha256: str, config: str):
    from learning.checkpoints import load_model

    from .models import file_sha256

    if file_sha256(path) != sha256:  # a worker (maybe on another machine) checks what it loads
        raise ValueError(f"{path} does not have the SHA-256 of its manifest entry ({sha256[:12]}...)")
    return load_model(path, config=config, device=device)


@lru_cache(maxsize=2)
def _env(config: str, task: str, ppw: float, image_size: int, actions: int):
    import control

    return control.make_env(config, task, points_per_wavelength=ppw, image_size=image_size, episode_actions=actions)


def run_one(job: dict) -> dict:
    """One run of the protocol: ``job`` = config, task, method, seed (the run: layout ``seed`` of the
    layout ``stream``), ppw, image_size, actions, mpc options, model path and training seed (learned
    methods), starts (the optimum), device, frames (capture the field for the animation).
    Returns the tidy row, the per-action series and, if asked, the frames."""
    import torch

    import control

    torch.set_num_threads(1)
    env = _env(job["config"], job["task"], job["ppw"], job["image_size"], job["actions"])
    window = (0.5 * job["actions"] * env.interval, job["actions"] * env.interval)
    method, seed, stream = job["method"], int(job["seed"]), job["stream"]
    extra, initial = {}, None
    if method == "random":
        policy = control.RandomPolicy(env.action_space, seed=0, stream=stream)
    elif method in LEARNED:
        model = _model(job["model"], job["device"], job["model_sha256"], job["config"])
        policy = control.RandomShootingMPC(
            model, job["task"], env.robot, seed=0, name=method, stream=stream, **job["mpc"]
        )
    elif method == "gbo":
        res = control.optimize_layout(job["config"], job["task"], seed=seed, stream=stream)
        policy, initial = control.StaticPolicy(env.action_space), res.state
        extra = {
            "metric_tmatrix": res.metric,
            "gbo_wall_s": res.wall_s,
            "gbo_success": bool(res.success),
            "gbo_start": " ".join(f"{v:.6g}" for v in res.initial_state),
        }
    elif method == "optimum" and job.get("reference"):
        ref = reference_row(job["reference"], job["config"], job["task"])
        policy, initial = control.StaticPolicy(env.action_space), np.array([float(v) for v in ref["state"].split()])
        extra = {
            "metric_tmatrix": float(ref["metric_tmatrix"]),
            "gbo_wall_s": 0.0,
            "starts": int(ref["starts"]),
            "within_5pct": int(ref["within_5pct"]),
            "best_start": ref["best_start"],
            "state": ref["state"],
        }
    elif method == "optimum":
        t = time.perf_counter()
        starts = control.optimize_layouts(job["config"], job["task"], seeds=range(job["starts"]), stream=stream)
        task = control.get_task(job["task"])
        res = min(starts, key=lambda r: task.objective(r.metric))
        policy, initial = control.StaticPolicy(env.action_space), res.state
        extra = {
            "metric_tmatrix": res.metric,
            "gbo_wall_s": time.perf_counter() - t,
            "starts": len(starts),
            "best_start": res.seed,
            "gbo_start": " ".join(f"{v:.6g}" for v in res.initial_state),
            "state": " ".join(repr(float(v)) for v in res.state),
        }
    else:
        raise ValueError(f"unknown method {method!r}; valid methods are {list(METHODS)}")
    frames = []

    def grab(e, step):
        if (step + 1) % FRAME_EVERY == 0:
            frames.append(
                (
                    e.sim.scattered_pressure()[::2, ::2].astype(np.float16),
                    e.cylinders.centers.copy(),
                    e.cylinders.radii.copy(),
                )
            )

    start = time.perf_counter()
    ro = control.evaluate(
        env,
        policy,
        seed,
        method=method,
        initial_state=initial,
        window=window,
        frame_callback=grab if job.get("frames") else None,
        stream=stream,
    )
    row = dict(
        ro.row,
        **extra,
        run_wall_s=time.perf_counter() - start,
        model_sha256=job.get("model_sha256"),
        training_seed=job.get("training_seed"),
    )
    if method in ("gbo", "optimum"):
        row["plan_s_per_action"] = extra["gbo_wall_s"] / ro.row["actions"]  # optimization, spread per action
    per_action = (
        ro.series.groupby("action")
        .agg(time=("time", "max"), E_sc=("E_sc", "mean"), E_focus=("E_focus", "mean"))
        .reset_index()
    )
    out = {"row": row, "series": per_action.to_dict(orient="list"), "states": ro.states.tolist()}
    if frames:
        out["frames"] = frames
    return out


def _run_path(out: Path, job: dict) -> Path:
    trained = "" if job.get("training_seed") is None else f"_t{int(job['training_seed'])}"
    return out / "runs" / f"{job['config']}_{job['task']}_{job['method']}{trained}_{int(job['seed']):02d}.json"


def _save_run(out: Path, job: dict, result: dict) -> None:
    path = _run_path(out, job)
    if "frames" in result:
        f = result.pop("frames")
        np.savez_compressed(
            path.with_suffix(".frames.npz"),
            field=np.stack([a for a, _, _ in f]),
            centers=np.stack([c for _, c, _ in f]),
            radii=np.stack([r for _, _, r in f]),
        )
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(result, default=float))
    os.replace(tmp, path)


def _finished(out: Path, job: dict) -> bool:
    """A run is reused on resume only if its file exists, was made with the same model file, and
    has its animation frames where they were asked for."""
    path = _run_path(out, job)
    if not path.exists():
        return False
    if json.loads(path.read_text())["row"].get("model_sha256") != job.get("model_sha256"):
        return False
    return not job.get("frames") or path.with_suffix(".frames.npz").exists()


def _execute(out: Path, jobs: list, workers: int, scheduler: str | None) -> None:
    todo = [j for j in jobs if not _finished(out, j)]
    if not todo:
        return
    from common.progress import progress_bar

    bar = progress_bar(True, len(todo), "table runs", "run")
    for job, result in map_tasks(run_one, todo, workers, scheduler or os.environ.get("WAVECONTROL_SCHEDULER")):
        _save_run(out, job, result)
        bar.update(1)
    bar.close()


def _cost(job):  # longest first, for the balance of the parallel workers
    return (
        {"aem": 3, "node": 3, "optimum": 3, "gbo": 2, "random": 1}[job["method"]],
        {"P4": 3, "F2": 2, "P2": 2}.get(job["config"], 1),
    )


def _job_base(settings: dict, device: str, stream: str) -> dict:
    """What every run of a table shares: the grid, the episode, the planner, where models run."""
    return dict(
        ppw=settings["ppw"],
        image_size=settings["image_size"],
        actions=settings["actions"],
        mpc=settings["mpc"],
        device=device,
        stream=stream,
        model=None,
        model_sha256=None,
        training_seed=None,
        frames=False,
    )


def _optimum_provenance(cfg) -> dict:
    """What the page says of its optimum rows: the starts, and the reference file they came from."""
    ref = cfg.get("optimum_reference")
    if ref is None:
        return dict(optimum_starts=cfg["optimum_starts"])
    from .models import file_sha256

    table = pd.read_csv(ref)
    return dict(
        optimum_starts=f"{int(table.starts.min())}-{int(table.starts.max())}"
        if table.starts.nunique() > 1
        else int(table.starts.iloc[0]),
        optimum_reference=str(Path(ref).name),
        optimum_reference_sha256=file_sha256(ref),
    )


def ratios_figure(df: pd.DataFrame, path: Path) -> None:
    """Each method's mean over the optimum per cell (suppress: above 1 is worse; focus: below 1)."""
    import matplotlib.pyplot as plt

    summary = summarize(df)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    methods = [m for m in ("random", "node", "aem", "gbo") if m in set(df.method)]
    for ax, task in zip(axes, TASK_NAMES):
        s = summary[summary.task == task]
        configs = [c for c in CONFIGS if c in set(s.config)]
        for j, m in enumerate(methods):
            r = s[s.method == m].set_index("config").reindex(configs)
            ax.bar(np.arange(len(configs)) + 0.2 * (j - 1.5), r["to_optimum"], width=0.2, label=m)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xticks(range(len(configs)), configs)
        ax.set_yscale("log")
        ax.set_title(f"{task}: mean / optimum")
    axes[0].legend(fontsize=8)
    save_figure(fig, path, dpi=100, tight=True)


def _source(folder: Path) -> tuple[pd.DataFrame, dict]:
    """The runs and provenance of a table to re-base, checked."""
    meta = json.loads((folder / "results.json").read_text())
    if meta.get("preset") not in PRESETS:
        raise ValueError(f"{folder / 'results.json'} names preset {meta.get('preset')!r}; valid are {list(PRESETS)}")
    return pd.read_csv(folder / "table1.csv"), meta


def rebase(run) -> pd.DataFrame:
    """A table's runs (``--rebase``: its ``table1.csv`` and ``results.json``) with their optimum rows
    replaced by the reference optimum held static in the FDTD at the table's settings; every other
    row is the original run's. Writes ``table1.csv``, ``summary.csv``, ``comparison.csv``,
    ``goals.csv`` / ``goals.md`` and the results page."""
    cfg, out = run.cfg, run.out
    old, meta = _source(run.args.rebase)
    base = dict(
        _job_base(PRESETS[meta["preset"]], "cpu", meta.get("stream", "test")),
        method="optimum",
        seed=0,
        reference=cfg["optimum_reference"],
        starts=0,
    )
    cells = old[["config", "task"]].drop_duplicates().itertuples(index=False)
    rows = [run_one(dict(base, config=c, task=t))["row"] for c, t in cells]
    df = pd.concat([old[old.method != "optimum"], pd.DataFrame(rows)], ignore_index=True)
    df["training_seed"] = df["training_seed"].astype("Int64")
    df = df.sort_values(["config", "task", "method", "training_seed", "seed"], na_position="first")
    df.to_csv(out / "table1.csv", index=False)
    summarize(df).to_csv(out / "summary.csv", index=False)
    compare(df).to_csv(out / "comparison.csv", index=False)
    goal_table(df).to_csv(out / "goals.csv", index=False)
    (out / "goals.md").write_text(goals(df) + "\n")
    ratios_figure(df, out / "ratios.png")
    # the page stays the source's, its provenance too: the re-basing is named beside it
    new = provenance("table1", meta["preset"], run.argv, run.started, **_optimum_provenance(cfg))
    rebased = {k: new[k] for k in ("command", "commit", "dirty", "date", "machine", "wall_s")}
    reference = {k: new[k] for k in ("optimum_starts", "optimum_reference", "optimum_reference_sha256")}
    write_results(out, dict(meta, **reference, rebased=rebased))
    return df


def _options(ap) -> None:
    from control.scenarios import STREAMS

    ap.add_argument(
        "--stream",
        default="test",
        help=f"layout stream of the runs, one of {list(STREAMS)} (test: "
        "every reported table; validation: for tuning settings)",
    )
    ap.add_argument("--models", type=Path, default=None, help="models folder (MANIFEST.json); default the preset's")
    ap.add_argument("--retrain", action="store_true", help="generate datasets and train the models in --out")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (or $WAVECONTROL_SCHEDULER)")
    ap.add_argument("--device", default="cpu", help="device of the learned models (cpu or cuda)")
    ap.add_argument("--no-goals", action="store_true", help="MPC without the goal search (the paper's planner)")
    ap.add_argument(
        "--goal-score",
        choices=SCORES,
        default="steady",
        help="rank goals by the cold steady prediction, or rescore the best by the rollout of transit plus hold",
    )
    ap.add_argument(
        "--refine",
        type=int,
        default=0,
        help="Adam steps through the differentiable model refining random shooting's winner (0: none)",
    )
    ap.add_argument(
        "--optimum-reference",
        default=None,
        help="optima.csv of `studies optimum` for the optimum rows (default the preset's; 'none': GBO starts here)",
    )
    ap.add_argument(
        "--rebase",
        type=Path,
        default=None,
        help="a table's results folder: keep its runs, replace its optimum rows by the reference's, held in the FDTD",
    )


def _configure(cfg: dict, args) -> dict:
    import torch

    from control.scenarios import check_stream

    if args.optimum_reference is not None:
        cfg["optimum_reference"] = None if args.optimum_reference == "none" else args.optimum_reference
    if cfg["optimum_reference"] is not None:
        for c in cfg["configs"]:
            for t in cfg["tasks"]:
                reference_row(cfg["optimum_reference"], c, t)  # every cell asked has its row, before any run
    if args.rebase is not None:
        if cfg["optimum_reference"] is None:
            raise ValueError("--rebase replaces the optimum rows by a reference: pass --optimum-reference optima.csv")
        if args.resume:
            raise ValueError("--rebase writes a new table from its source's runs: it does not resume")
        _source(args.rebase)
        return dict(rebase=str(args.rebase), **cfg)
    if args.refine:
        cfg["mpc"] = dict(cfg["mpc"], refine=int(args.refine))
    if args.no_goals:
        cfg["mpc"] = {k: v for k, v in cfg["mpc"].items() if k != "goals"}
    elif args.goal_score != "steady":
        cfg["mpc"] = dict(cfg["mpc"], goals=dict(cfg["mpc"]["goals"], score=args.goal_score))
    check_names(cfg["configs"], CONFIGS + ("R",), "configuration")
    check_names(cfg["tasks"], TASK_NAMES, "task")
    check_names(cfg["methods"], METHODS, "method")
    cfg["stream"] = check_stream(args.stream)
    for key in ("seeds", "training_seeds"):
        if cfg[key] < 1:
            raise ValueError(f"--{key.replace('_', '-')} must be at least 1; got {cfg[key]}")
    if args.device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda asked but no CUDA device is available; use --device cpu")
    recorded = ("configs", "tasks", "methods", "seeds", "ppw", "image_size", "actions", "mpc")
    return dict(
        {k: cfg[k] for k in recorded},
        models=str(args.models or cfg["models"]),
        retrain=args.retrain,
        device=args.device,
        stream=cfg["stream"],
        training_seeds=cfg["training_seeds"],
        optimum_starts=cfg["optimum_starts"],
        # the reference by its content: a resume must not keep optimum rows of a file since rewritten
        optimum_reference=None if cfg["optimum_reference"] is None else file_sha256(cfg["optimum_reference"]),
        **{k: cfg[k] for k in ("animate", "data", "training")},
    )


def _run(run) -> pd.DataFrame:
    import control
    from control.scenarios import get_configuration

    if run.args.rebase is not None:
        return rebase(run)
    args, cfg, out, timings = run.args, run.cfg, run.out, run.timings
    configs, tasks, methods, stream = cfg["configs"], cfg["tasks"], cfg["methods"], cfg["stream"]
    seeds, training_seeds = cfg["seeds"], cfg["training_seeds"]
    (out / "runs").mkdir(exist_ok=True)
    learned = [m for m in methods if m in LEARNED]
    checkpoints = {}  # (config, method) -> [(training seed, path, sha256), ...]
    # the grid's step (models are checked against it); this also fills the incident-field cache once,
    # before the workers start
    dt = control.make_env(
        configs[0], "suppress", points_per_wavelength=cfg["ppw"], image_size=cfg["image_size"]
    ).grid.dt
    layouts = {c: np.array([get_configuration(c).initial_state(i, stream) for i in range(seeds)]) for c in configs}
    if learned:
        folder = args.models or cfg["models"]
        with run.timed("models (s)"):
            if args.retrain or folder is None:
                folder = train_models(
                    out,
                    configs,
                    learned,
                    data=dict(cfg["data"], image_size=cfg["image_size"], points_per_wavelength=cfg["ppw"]),
                    training=cfg["training"],
                    seeds=range(args.seed, args.seed + training_seeds),
                    workers=max(1, args.workers),
                    scheduler=args.scheduler,
                    device=args.device,
                )
        checkpoints = load_models(
            folder,
            configs,
            learned,
            image_size=cfg["image_size"],
            dt=dt,
            device=args.device,
            training_seeds=training_seeds,
            layouts=layouts,
            stream=stream,
        )
    jobs = []
    base = _job_base(cfg, args.device, stream)
    for config in configs:
        for task in tasks:
            for method in methods:
                cell = dict(base, config=config, task=task, method=method)
                if method == "optimum":
                    jobs.append(dict(cell, seed=0, starts=cfg["optimum_starts"], reference=cfg["optimum_reference"]))
                    continue
                # learned methods: every trained model of the configuration (the first training_seeds of them)
                models = checkpoints[(config, method)][:training_seeds] if method in LEARNED else [(None, None, None)]
                for k, path, sha in models:
                    model = dict(training_seed=k, model=None if path is None else str(path), model_sha256=sha)
                    for seed in range(seeds):
                        job = dict(cell, seed=seed, **model)
                        job["frames"] = (
                            config == cfg["animate"]
                            and task == "focus"
                            and seed == 0
                            and method in ("aem", "random")
                            and k in (None, models[0][0])
                        )
                        jobs.append(job)
    jobs.sort(key=_cost, reverse=True)
    with run.timed("runs (s)"):
        _execute(out, jobs, args.workers, args.scheduler)
    results = [json.loads(_run_path(out, j).read_text()) for j in jobs]
    df = pd.DataFrame([r["row"] for r in results])
    df["training_seed"] = df["training_seed"].astype("Int64")
    df = df.sort_values(["config", "task", "method", "training_seed", "seed"], na_position="first")
    df.to_csv(out / "table1.csv", index=False)
    summary = summarize(df)
    summary.to_csv(out / "summary.csv", index=False)
    compare(df).to_csv(out / "comparison.csv", index=False)
    goal_table(df).to_csv(out / "goals.csv", index=False)
    md = paper_table(summary)
    (out / "table1.md").write_text(md + "\n")
    (out / "table1.tex").write_text(latex_table(summary))
    goal_md = goals(df) if "aem" in methods else ""
    (out / "goals.md").write_text(goal_md + "\n")
    series = []
    for j, r in zip(jobs, results):
        s = pd.DataFrame(r["series"])
        s["config"], s["task"], s["method"], s["seed"] = j["config"], j["task"], j["method"], j["seed"]
        series.append(s)
    series = pd.concat(series, ignore_index=True)
    fig_config = "F2" if "F2" in configs else configs[0]
    timeseries_figure(series, out / "fig4.png", [fig_config])
    timeseries_figure(series, out / "timeseries.png", configs)
    anim = [j for j in jobs if j["frames"]]
    if len(anim) == 2:
        animation(
            {j["method"]: _run_path(out, j).with_suffix(".frames.npz") for j in anim},
            out / "control.gif",
            title=f"{cfg['animate']} focus, run 0",
            every=FRAME_EVERY,
        )
    timings.update({f"plan s/action {m}": float(df[df.method == m].plan_s_per_action.mean()) for m in methods})
    run.write_results(
        stream=stream,
        runs=seeds,
        training_seeds=training_seeds if learned else 0,
        **_optimum_provenance(cfg),
        run_s=float(df.run_wall_s.sum()),
        workers=args.workers,
    )
    print(md)
    print()
    print(goal_md)
    return df


STUDY = Study(
    "table1",
    __doc__,
    PRESETS,
    _run,
    render,
    result_files,
    options=_options,
    configure=_configure,
    overrides=dict(
        configs=f"subset of {list(CONFIGS)}",
        tasks=f"subset of {list(TASK_NAMES)}",
        methods=f"subset of {list(METHODS)}",
        seeds="runs per cell (test layouts 0..N-1; the protocol has 12)",
        training_seeds="trained models per configuration and learned method (at least 3 in the protocol)",
    ),
    workers="parallel runs (joblib)",
    # a run's file is keyed by its cell, method, training seed and layout (and checked against its model's
    # hash), and the table holds the runs this invocation asks for: a resume may add cells, methods or runs
    resumable=("configs", "tasks", "methods", "seeds"),
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
