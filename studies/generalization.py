"""The generalization benchmark: controllers on test *tasks* (source positions and focus regions no
dataset, training run or reference of a training task drew), against each test task's own optimum.

In the paper's table every start of a cell shares one optimum, so a controller that learned one
layout per cell would win it. Here each episode's task comes from a task family
(:mod:`control.families`: for suppress the source anywhere in a frame around the layouts; for focus
the source in a box left of the layouts and a 7.5 m square region anywhere right of x = 0.25 m; for
suppress_near, beyond the presets, a frame 2-3.5 m outside P2s's smaller layouts), and the test tasks
lie at least 1.5 m (task distance) from every training and validation task. A cell is a
configuration and a family that serves it (:func:`served_cells`). Per configuration, family, test
task and test layout:

- ``random``: uniform actions (the paper's baseline);
- ``gbo``: GBO (SLSQP on the T-matrix solution) from the run's own start layout on the test task,
  held static in the FDTD (start ``i`` of the optimum's starts is test layout ``i``);
- ``memorizer``: the optimum of the *nearest training task* (task distance), held static: what a
  controller that memorized the training tasks' answers would do at best (it is placed there at
  t = 0, as GBO's layouts are, so it is an upper bound of a memorizer that drives). A controller
  that generalizes must beat it;
- ``optimum``: the best of ``starts`` GBO starts on the test task from its test layouts and one more
  from the memorizer's layout (the optimum is the best of the starts and of any better layout a
  method is placed at), held static: the reference of every ratio. The training tasks' optima are
  found from ``starts`` training-stream layouts;
- a user's controller (``--controller module:factory`` or ``file.py:factory``, ``factory(env)`` returning an object with
  ``act(obs, info)`` and optionally ``reset(run)``; ``env`` is the family environment,
  ``wavecontrol/<config>-<family>-family-v0``, whose observation carries the task).

Every method is measured in the FDTD at the table's settings: the steady metric is the mean of the
task's signal over the second half of the episode (0.10-0.20 s at 200 actions), in Pa^2 m^2. The
ratio of a run is its metric over its test task's optimum (the optimum held static in the FDTD);
a cell's ratio is the mean over its runs (tasks x layouts) with a 95 % bootstrap interval over the
runs (:func:`studies.intervals.ratio_interval`). Suppression: lower is better (the optimum is 1);
focus: higher (the optimum is 1).

Outputs: ``starts/`` and ``runs/`` (one file per GBO start and per rollout: resumable),
``starts.csv``, ``optima.csv`` (one row per task: its best layout and FDTD value), ``runs.csv``,
``summary.csv``, ``ratios.png``, ``results.md``.

    python -m studies generalization --quick --out results/generalization
    python -m studies generalization --quick --controller mypackage.mine:make_policy --out results/mine
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from ._study import Study, check_names, figure, map_tasks, markdown_table, module_main, presets, save_figure
from .table1 import _TRAINING, QUICK_MPC, SMOKE_MPC

CONFIGS = ("P1", "P2", "P4", "F2")
FAMILY_NAMES = ("focus", "suppress")
#: Beyond the presets' configurations: P2s, whose layouts the family suppress_near serves (the
#: presets' families serve every configuration of CONFIGS; a cell is a configuration and a family
#: it serves). Any registered family may be asked for (control.families.FAMILIES).
_MORE_CONFIGS = ("P2s",)
LEARNED = ("aem", "node")
METHODS = ("random", "gbo", "memorizer", "optimum", *LEARNED, "sac")
#: The learned models' data: travel-hold episodes of the family's training tasks on training layouts
#: (episode e runs training task e mod 16), as many as a quick table model's own set.
_DATA = dict(episodes=48, actions=200, policy="travel_hold")
PRESETS = presets(
    dict(
        configs=list(CONFIGS),
        families=list(FAMILY_NAMES),
        methods=["random", "gbo", "memorizer", "optimum"],
        test_tasks=3,
        layouts=3,
        starts=24,
        ppw=12.0,
        image_size=64,
        actions=200,
        training_seeds=3,
        data=_DATA,
        descent_episodes=0,
        # the descent policy's holds (control.DescentPolicy's defaults: a settled 20-action hold)
        descent=dict(hold=20, measure=5, warmup=30),
        training=_TRAINING,
        mpc=QUICK_MPC,
        # SAC's settings (learning.sac.SACConfig) beyond the study's grid: the budget of a quick model's data
        sac=dict(budget=48_000),
    ),
    smoke=dict(
        configs=["P1"], test_tasks=1, layouts=1, starts=2, ppw=8.0, image_size=16, actions=12, training_seeds=2,
        data=dict(episodes=2, actions=12, policy="travel_hold"), descent=dict(hold=3, measure=1, warmup=3), mpc=SMOKE_MPC,
        training=dict(_TRAINING, horizon=4, epochs=1, steps_per_epoch=2, batch=4),
        sac=dict(budget=300, learning_starts=100, batch_size=32, net_arch=[64, 64], image_pixels=8, checkpoint_every=100),
    ),
    full=dict(test_tasks=8, layouts=12, starts=48, ppw=20.0, image_size=128, sac=dict(budget=118_400, checkpoint_every=10_000)),
)  # fmt: skip
#: A start ends in the optimum's basin when its value is within this share of the best.
WITHIN = 0.05


# -- the tasks -------------------------------------------------------------------------------------
def served_cells(configs, families) -> list[tuple[str, str]]:
    """The (configuration, family) pairs of a run: each configuration with each family that serves it
    (none of its sources within reach of the configuration's cylinders,
    :meth:`control.families.TaskFamily.serves`)."""
    from control.families import get_family
    from control.scenarios import get_configuration

    return [(c, f) for c in configs for f in families if get_family(f).serves(get_configuration(c))]


def test_tasks(family: str, count: int) -> list[int]:
    """The test tasks a run covers: the first ``count`` of the family's test stream."""
    from control.families import get_family

    fam = get_family(family)
    if not 1 <= count <= fam.count("test"):
        raise ValueError(f"family {family} has {fam.count('test')} test tasks; asked for {count}")
    return list(range(count))


def memorized(family: str, tasks) -> dict[int, tuple[int, float]]:
    """For each test task index: the nearest training task (index, task distance m)."""
    from control.families import get_family

    fam = get_family(family)
    return {j: fam.nearest(fam.get("test", j), "train") for j in tasks}


def _spec(family: str, stream: str, index: int):
    from control.families import get_family

    return get_family(family).get(stream, index)


# -- the references: GBO starts per task ---------------------------------------------------------
def _start_path(out: Path, job: dict) -> Path:
    kind = "m" if job.get("initial") is not None else ""
    name = f"{job['config']}_{job['family']}_{job['stream']}{job['task_id']:02d}_{kind}{job['start']:03d}.json"
    return out / "starts" / name


def run_start(job: dict) -> dict:
    """One GBO start on one task: from layout ``start`` of the test layout stream for a test task
    (start ``i`` is the single-start GBO of run ``i``), of the training stream for a training task,
    or from ``initial`` (a test task's start from the memorizer's layout; ``kind`` names such a start
    in the record, default ``memorizer``)."""
    import control
    from control.scenarios import get_configuration

    spec = _spec(job["family"], job["stream"], job["task_id"])
    config = spec.configuration(get_configuration(job["config"]))
    initial = job.get("initial")
    initial = None if initial is None else np.array([float(v) for v in initial.split()])
    res = control.optimize_layout(config, spec.task, initial=initial, seed=job["start"], stream=job["stream"])
    return dict(
        config=job["config"],
        family=job["family"],
        stream=job["stream"],
        task_id=job["task_id"],
        start=job["start"],
        kind=job.get("kind", "memorizer" if initial is not None else "layout"),
        initial_metric=res.initial_metric,
        metric_tmatrix=res.metric,
        success=bool(res.success),
        wall_s=res.wall_s,
        state=" ".join(repr(float(v)) for v in res.state),
    )


def optima(starts: pd.DataFrame) -> pd.DataFrame:
    """One row per (config, family, stream, task): the best start and the starts within ``WITHIN`` of it."""
    from control.families import get_family

    rows = []
    for (config, family, stream, task_id), g in starts.groupby(["config", "family", "stream", "task_id"], sort=True):
        sense = 1 if get_family(family).task == "focus" else -1
        best = g.loc[(-sense * g.metric_tmatrix).idxmin()]
        within = int((np.abs(g.metric_tmatrix - best.metric_tmatrix) <= WITHIN * abs(best.metric_tmatrix)).sum())
        rows.append(
            dict(
                config=config,
                family=family,
                stream=stream,
                task_id=int(task_id),
                metric_tmatrix=float(best.metric_tmatrix),
                state=best.state,
                best_start=f"{best.kind} {int(best.start)}",
                starts=len(g),
                within_5pct=within,
            )
        )
    return pd.DataFrame(rows)


# -- the rollouts ----------------------------------------------------------------------------------
def _run_path(out: Path, job: dict) -> Path:
    layout = "static" if job["layout"] is None else f"{job['layout']:02d}"
    trained = "" if job.get("training_seed") is None else f"_t{int(job['training_seed'])}"
    name = f"{job['config']}_{job['family']}_{job['task_id']:02d}_{job['method']}{trained}_{layout}.json"
    return out / "runs" / name


def load_controller(path: str):
    """The factory ``module:attribute`` or ``file.py:attribute`` names (a ValueError says what is wrong)."""
    module, sep, attr = str(path).rpartition(":")
    if not sep or not module or not attr:
        raise ValueError(
            f"a controller is named module:factory or file.py:factory (e.g. mypackage.mine:make_policy); got {path!r}"
        )
    try:
        if module.endswith(".py"):
            spec = importlib.util.spec_from_file_location(Path(module).stem, module)
            if spec is None or not Path(module).is_file():
                raise ImportError(f"no file {module}")
            loaded = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(loaded)
        else:
            loaded = importlib.import_module(module)
        factory = getattr(loaded, attr)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"cannot load the controller {path!r}: {err}") from None
    if not callable(factory):
        raise ValueError(f"the controller {path!r} is not callable: factory(env) must return a policy")
    return factory


def controller_name(path: str) -> str:
    """A controller's method name: its module's (or file's) last name and its factory,
    ``away_from_source.make_policy``."""
    module, _, attr = str(path).rpartition(":")
    stem = Path(module).stem if module.endswith(".py") else module.rpartition(".")[2]
    return f"{stem}.{attr}"


def run_one(job: dict) -> dict:
    """One rollout in the family environment: ``job`` = config, family, task_id (a test task), method,
    layout (a test layout, or None for a layout held static from t = 0), state (static methods),
    controller (a user's), ppw, image_size, actions."""
    import torch

    import control
    from control.env import WaveEnv

    torch.set_num_threads(1)
    family = control.get_family(job["family"])
    env = WaveEnv(
        job["config"],
        family.task,
        family=family,
        points_per_wavelength=job["ppw"],
        image_size=job["image_size"],
        episode_actions=job["actions"],
    )
    window = (0.5 * job["actions"] * env.interval, job["actions"] * env.interval)
    method, initial = job["method"], None
    run = 0 if job["layout"] is None else int(job["layout"])
    if method == "random":
        policy = control.RandomPolicy(env.action_space, seed=0, stream="test")
    elif method in LEARNED:
        from .table1 import _model

        env.reset(seed=run, options={"run": run, "stream": "test", "task": job["task_id"]})  # the task's robot
        model = _model(job["model"], "cpu", job["model_sha256"], job["config"])
        policy = control.RandomShootingMPC(
            model, family.task, env.robot, seed=0, name=method, stream="test", **job["mpc"]
        )
    elif method == "sac":
        from learning.sac import SACPolicy

        policy = SACPolicy.load(job["model"])
    elif job.get("state") is not None:
        policy, initial = control.StaticPolicy(env.action_space), np.array([float(v) for v in job["state"].split()])
    elif job.get("controller"):
        policy = load_controller(job["controller"])(env)
    else:
        raise ValueError(f"unknown method {method!r}; valid methods are {list(METHODS)} or a --controller")
    ro = control.evaluate(
        env, policy, run, method=method, initial_state=initial, window=window, task=job["task_id"], stream="test"
    )
    end = " ".join(repr(float(v)) for v in ro.states[-1])
    return dict(ro.row, layout=job["layout"], state_end=end, training_seed=job.get("training_seed"))


def cached_map(fn, jobs: list, path, workers: int, what: str) -> None:
    """Run ``fn`` on every job whose file ``path(job)`` is missing (in ``workers`` processes, under a
    progress bar named ``what``), each result written to its file as JSON (to a temporary name, then
    renamed: a killed run keeps every finished job and none half-written)."""
    from common.progress import progress_bar

    todo = [j for j in jobs if not path(j).exists()]
    bar = progress_bar(bool(todo), len(todo), what, what.split()[-1])
    for job, row in map_tasks(fn, todo, workers):
        p = path(job)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(json.dumps(row, default=float))
        os.replace(tmp, p)
        bar.update(1)
    bar.close()


def _cost(job) -> int:  # longest first, for the balance of the parallel workers
    return {"P4": 0, "P2": 1, "F2": 2}.get(job["config"], 3)


# -- the table -------------------------------------------------------------------------------------
def ratios(runs: pd.DataFrame, table: pd.DataFrame) -> pd.DataFrame:
    """Each run's metric over its test task's optimum (held static in the FDTD); a static method's
    one rollout stands for every layout of its task."""
    opt = table[table.stream == "test"].set_index(["config", "family", "task_id"]).metric_fdtd
    out = runs.copy()
    out["optimum_fdtd"] = [opt[r.config, r.family, r.task_id] for r in out.itertuples()]
    out["ratio"] = out.metric / out.optimum_fdtd
    return out


def summary(runs: pd.DataFrame, layouts: int) -> pd.DataFrame:
    """Per (config, family, method): the mean ratio to each test task's optimum over tasks x layouts,
    with its 95 % interval (a static method's task value repeated over the layouts)."""
    from .intervals import ratio_interval

    rows = []
    for (config, family, method), g in runs.groupby(["config", "family", "method"], sort=True):
        static = g.layout.isna().all()
        values = np.repeat(g.ratio.to_numpy(), layouts) if static else g.ratio.to_numpy()
        if "training_seed" in g and g.training_seed.notna().all():  # (training seeds, runs)
            values = g.pivot_table(index="training_seed", columns=["task_id", "layout"], values="ratio").to_numpy()
        iv = ratio_interval(values, 1.0)
        rows.append(
            dict(
                config=config,
                family=family,
                method=method,
                ratio=iv.ratio,
                low=iv.low,
                high=iv.high,
                runs=int(np.shape(values)[-1]),
                seeds=int(np.shape(values)[0]) if np.ndim(values) == 2 else 1,
                tasks=g.task_id.nunique(),
                metric_mean=float(g.metric.mean()),
            )
        )
    return pd.DataFrame(rows)


def paired(runs: pd.DataFrame) -> pd.DataFrame:
    """Per cell: AEM-MPC over NODE-MPC, paired by training seed, task and layout (the ratio of the mean
    ratios to the optimum, with its interval): below 1 AEM suppresses better, above 1 it focuses better."""
    from control.families import get_family

    from .intervals import ratio_interval

    rows = []
    for (config, family), g in runs[runs.method.isin(LEARNED)].groupby(["config", "family"], sort=True):
        grids = {
            m: g[g.method == m].pivot_table(index="training_seed", columns=["task_id", "layout"], values="ratio")
            for m in LEARNED
        }
        if any(v.empty for v in grids.values()) or not grids["aem"].index.equals(grids["node"].index):
            continue
        a, b = grids["aem"], grids["node"][grids["aem"].columns]
        iv = ratio_interval(a.to_numpy(), b.to_numpy())
        suppress = get_family(family).task == "suppress"
        better = iv.high < 1 if suppress else iv.low > 1
        worse = iv.low > 1 if suppress else iv.high < 1
        verdict = "AEM better" if better else ("NODE better" if worse else "not distinguishable")
        rows.append(dict(config=config, family=family, ratio=iv.ratio, low=iv.low, high=iv.high, verdict=verdict))
    return pd.DataFrame(rows, columns=["config", "family", "ratio", "low", "high", "verdict"])


def ratios_figure(summ: pd.DataFrame, path: Path) -> None:
    """Each cell's ratios to the test tasks' optima, with their intervals (log scale)."""
    import matplotlib.pyplot as plt

    cells = sorted(summ.groupby(["family", "config"]).groups)
    methods = list(dict.fromkeys(summ.method))
    fig, axes = plt.subplots(1, len(cells), figsize=(2.6 * len(cells), 3.2), squeeze=False)
    for ax, (family, config) in zip(axes[0], cells):
        g = summ[(summ.family == family) & (summ.config == config)].set_index("method")
        for i, m in enumerate(methods):
            if m in g.index:
                r = g.loc[m]
                ax.errorbar([i], [r.ratio], yerr=[[r.ratio - r.low], [r.high - r.ratio]], fmt="o", capsize=3)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_yscale("log")
        ax.set_xticks(range(len(methods)), methods, rotation=60, fontsize=7)
        ax.set_title(f"{config} {family}", fontsize=9)
    axes[0, 0].set_ylabel("metric / test task's optimum")
    save_figure(fig, path, dpi=100, tight=True)


def result_files(meta: dict) -> tuple[str, ...]:
    """The files a page is rendered from: ``paired.csv`` too where the run had learned methods."""
    learned = ("paired.csv",) if meta.get("learned") else ()
    return ("summary.csv", *learned, "optima.csv", "runs.csv", "starts.csv", "ratios.png")


def render(page) -> str:
    """The results page, from ``summary.csv``, ``optima.csv`` and ``results.json``."""
    meta = page.meta
    summ, table = page.csv("summary.csv"), page.csv("optima.csv")
    methods = list(dict.fromkeys(summ.method))
    cells = sorted(summ.groupby(["family", "config"]).groups)
    cell = {(r.family, r.config, r.method): r for r in summ.itertuples()}

    def shown(f, c, m):
        r = cell.get((f, c, m))
        return "" if r is None else f"{r.ratio:.2f} [{r.low:.2f}, {r.high:.2f}]"

    test = table[table.stream == "test"]
    starts = page.csv("starts.csv")
    seeded = "kind" in starts and (starts.kind == "memorizer").any()
    memo_best = test.best_start.astype(str).str.startswith("memorizer").sum()
    reference = f"the best of {meta.get('starts')} GBO starts" + (
        " from its test layouts and one from the memorizer's layout" if seeded else ""
    )
    gap = table.pivot_table(index=["config", "family"], columns="stream", values="within_5pct", aggfunc="mean")
    learned = []
    if meta.get("learned"):
        pairs = page.csv("paired.csv")
        learned = [
            f"Learned methods ({', '.join(meta['learned'])}): task-conditioned models trained on each family's "
            f"training tasks and training layouts alone ({meta.get('training_seeds')} training seeds per configuration "
            f"and model; {_recipe_text(meta.get('data'))}), in the table's random-shooting MPC reading the task "
            "from the observation; their intervals take the spread over training seeds and runs. AEM-MPC over "
            "NODE-MPC, paired by training seed, task and layout (suppress: below 1 is AEM better; focus: above 1):",
            markdown_table(
                "family | config | AEM / NODE | verdict",
                (
                    f"{r.family} | {r.config} | {r.ratio:.2f} [{r.low:.2f}, {r.high:.2f}] | {r.verdict}"
                    for r in pairs.itertuples()
                ),
            ),
        ]
    if meta.get("sac"):
        learned.append(
            f"SAC (stable-baselines3, `learning.sac`): model-free, trained per configuration, family and training "
            f"seed ({meta.get('training_seeds')} seeds) on the family's training tasks and training layouts from the "
            f"environment's reward alone, {meta['sac'].get('budget')} environment actions each (the learned "
            "models' data budget), the study's grid; the deterministic actor on the test tasks."
        )
    return page.markdown(
        "Generalization to unseen tasks",
        page.provenance(),
        f"Test tasks 0-{meta.get('test_tasks', 1) - 1} of each family (sources and focus regions at least "
        f"{meta.get('separation')} m in task distance from every training and validation task), test layouts "
        f"0-{meta.get('layouts', 1) - 1}; each task's optimum is {reference}, held static in the FDTD. "
        "Ratio: a run's steady metric over its test task's optimum, mean over tasks x layouts, "
        "95 % bootstrap interval over the runs. Suppression: lower is better; focus: higher; the optimum is 1.00. "
        "*memorizer*: the nearest training task's optimum held static (a controller that memorized the training "
        "answers, placed there at t = 0).",
        markdown_table(
            "family | config | " + " | ".join(methods),
            (f"{f} | {c} | " + " | ".join(shown(f, c, m) for m in methods) for f, c in cells),
        ),
        figure("ratios.png"),
        *learned,
        "Per test task: its optimum (T-matrix and FDTD, Pa² m²), the starts within 5 % of it, and the nearest "
        "training task the memorizer uses.",
        markdown_table(
            "config | family | task | optimum (T-matrix) | FDTD | within 5 % of starts | nearest training task | "
            "distance (m)",
            (
                f"{r.config} | {r.family} | {r.task_id} | {r.metric_tmatrix:.4g} | {r.metric_fdtd:.4g} | "
                f"{r.within_5pct} / {r.starts} | {int(r.nearest_train)} | {r.nearest_distance:.2f}"
                for r in test.itertuples()
            ),
        ),
        f"Mean starts within 5 % of the optimum: test tasks {gap.get('test', pd.Series()).mean():.1f} of "
        f"{int(test.starts.max()) if len(test) else 0}, training tasks {gap.get('train', pd.Series()).mean():.1f} "
        f"of {meta.get('starts')}."
        + (
            f" The start from the memorizer's layout was the best of {int(memo_best)} of the {len(test)} test tasks "
            "(where a single start reaches the best, the optimum is likely not global)."
            if seeded
            else ""
        )
        + " Rollouts in `runs.csv`, GBO starts in `starts.csv`, the optima's layouts in `optima.csv`.",
    )


def migration_text(descent: dict) -> str:
    """A descent recipe's migration in words (``""`` where its chains do not migrate)."""
    m = descent.get("migrate")
    if not m:
        return ""
    if descent.get("migrate_from") == "nearest":
        return (
            f"; each episode first trying the incumbents of the {m} other chains whose tasks are nearest (task "
            "distance), as they ended the last segment"
        )
    return f"; each episode first trying the incumbents of the {m} other chains that ended the last segment with the best measured values"


def _recipe_text(data: dict | None) -> str:
    """The learned models' data, in words: ``data`` is ``{family: recipe}`` (pages written before
    that recorded the first family's recipe alone, and before any, none: travel-hold)."""
    if data is None:
        return "travel-hold data, the table's recipe"
    if "episodes" not in data:
        # the families' recipes differ only in the descent set's task kind, which the text leaves out
        texts = list(dict.fromkeys(_recipe_text(d) for d in data.values()))
        return "; ".join(texts)
    text = f"{data['episodes']} travel-hold episodes per training seed"
    if data.get("descent"):
        d = data["descent"]
        text += (
            f", joined with a descent set of {d['episodes']} episodes shared by the seeds ({d['chains']} chains, one "
            "per training task, each hold's next layout decided by the FDTD's measured signal" + migration_text(d) + ")"
        )
    return text


def _options(ap) -> None:
    ap.add_argument(
        "--controller",
        action="append",
        default=[],
        help="module:factory of a controller to add (factory(env) -> policy with act(obs, info)); repeatable",
    )
    descent_option(ap)


def descent_option(ap) -> None:
    """``--descent KEY=VALUE ...``: the descent set's settings over the preset's ``descent`` (parsed by
    :func:`learning.generation.descent_settings` in the study's ``configure``)."""
    ap.add_argument(
        "--descent",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="the descent set's settings over the preset's (learning.generation: hold, measure, warmup, patience, "
        "step, min_step, max_step, migrate, migrate_from)",
    )


def _configure(cfg: dict, args) -> None:
    from control.families import FAMILIES, get_family
    from learning.generation import descent_settings

    check_names(cfg["configs"], CONFIGS + _MORE_CONFIGS, "configuration")
    check_names(cfg["families"], tuple(FAMILIES), "family")
    served = served_cells(cfg["configs"], cfg["families"])
    for f in cfg["families"]:
        if not any(g == f for _, g in served):
            raise ValueError(
                f"family {f!r} serves none of the configurations {cfg['configs']} (a layout of each could come within "
                "the source clearance of its sources); add a configuration it serves (suppress_near: P2s)"
            )
    check_names(cfg["methods"], METHODS, "method")
    cfg["descent"] = dict(cfg["descent"], **descent_settings(args.descent))
    for f in cfg["families"]:
        test_tasks(f, cfg["test_tasks"])
    if not 1 <= cfg["layouts"] <= cfg["starts"]:
        raise ValueError(
            f"--layouts must lie in [1, starts = {cfg['starts']}]: run i's single-start GBO is start i; got "
            f"{cfg['layouts']}"
        )
    n = cfg["descent_episodes"]
    for f in cfg["families"]:
        count = get_family(f).count("train")
        if isinstance(n, bool) or not isinstance(n, int) or n < 0 or n % count:
            raise ValueError(
                f"--descent-episodes must be 0 (no descent set) or a multiple of the {count} training tasks of "
                f"family {f!r} (one chain per task, the same number of episodes each); got {n!r}"
            )
    for c in args.controller:
        load_controller(c)
    cfg["controllers"] = list(args.controller)
    cfg["separation"] = min(get_family(f).separation for f in cfg["families"])


def _train_sac(job: dict) -> str:
    """One SAC run (in a worker): ``job`` = config, family, seed, settings, out."""
    from control.families import get_family
    from learning.sac import SACConfig, train_sac

    settings = dict(job["settings"], net_arch=tuple(job["settings"].get("net_arch", (256, 256))))
    family = job["family"]
    task = get_family(family).task  # suppress_near holds suppress tasks
    train_sac(job["config"], task, family=family, out=job["out"], cfg=SACConfig(**settings), progress=False)
    return job["out"]


def _sac(run, configs, families) -> dict:
    """Train (or resume) SAC per configuration, family and training seed on the family's training tasks
    and training layouts (:func:`learning.sac.train_sac`; the study's grid, sensor image and episode
    length): ``{(config, family): [(seed, folder), ...]}``."""
    cfg, out = run.cfg, run.out
    seeds = range(run.args.seed, run.args.seed + cfg["training_seeds"])
    grid = dict(points_per_wavelength=cfg["ppw"], image_size=cfg["image_size"], episode_actions=cfg["actions"])
    jobs = [
        dict(
            config=c,
            family=f,
            settings=dict(cfg["sac"], seed=k, **grid),
            out=str(out / "sac" / f / c / f"seed{k}"),
            seed=k,
        )
        for c, f in served_cells(configs, families)
        for k in seeds
    ]
    with run.timed("SAC"):
        list(
            map_tasks(_train_sac, [j for j in jobs if not (Path(j["out"]) / "summary.json").exists()], run.args.workers)
        )
    found: dict = {}
    for j in jobs:
        found.setdefault((j["config"], j["family"]), []).append((j["seed"], j["out"]))
    return found


#: The seed of a family's descent set (its own stream family, apart from the training seeds' sets).
DESCENT_SEED = 100


def _data(cfg: dict, family: str) -> dict:
    """The learned models' data recipe of ``family``: each training seed's travel-hold set and, with
    ``descent_episodes``, a descent set shared by the seeds whose chain c improves training task c
    mod count on the FDTD's measured signal (one chain per training task; no model, no T-matrix)."""
    from control.families import get_family

    data = dict(cfg["data"], image_size=cfg["image_size"], points_per_wavelength=cfg["ppw"])
    if cfg.get("descent_episodes"):
        fam = get_family(family)
        chains = fam.count("train")
        data["descent"] = dict(
            episodes=cfg["descent_episodes"], seed=DESCENT_SEED, chains=chains, tasks=[fam.task], **cfg["descent"]
        )
    return data


def _models(run, configs, families, learned) -> dict:
    """Train (or resume) the task-conditioned models of each family on its training tasks, training
    layouts only (:func:`studies.models.train_models` with the recipe's ``family``), and load them,
    checked against the environment and the test layouts: ``{family: {(config, model): [(seed, path,
    sha256), ...]}}``."""
    from control.scenarios import get_configuration

    from .goal_search import sensor_dt
    from .models import load_models, train_models

    cfg, out = run.cfg, run.out
    seeds = range(run.args.seed, run.args.seed + cfg["training_seeds"])
    layouts = {
        c: np.stack([get_configuration(c).initial_state(i, "test") for i in range(cfg["layouts"])]) for c in configs
    }
    found = {}
    for f in families:
        served = [c for c, g in served_cells(configs, families) if g == f]
        with run.timed(f"models, {f}"):
            folder = train_models(
                out / "models" / f,
                served,
                learned,
                data=_data(cfg, f),
                training=dict(cfg["training"], family=f),
                seeds=seeds,
                workers=max(1, run.args.workers),
            )
        found[f] = {}
        for c in served:
            found[f].update(
                load_models(
                    folder,
                    [c],
                    learned,
                    image_size=cfg["image_size"],
                    dt=sensor_dt(c, cfg["ppw"]),
                    training_seeds=cfg["training_seeds"],
                    layouts=layouts,
                    stream="test",
                )
            )
    return found


def _run(run) -> pd.DataFrame:
    args, cfg, out = run.args, run.cfg, run.out
    configs, families, starts = cfg["configs"], cfg["families"], cfg["starts"]
    (out / "starts").mkdir(exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    tasks = {f: test_tasks(f, cfg["test_tasks"]) for f in families}
    nearest = {f: memorized(f, tasks[f]) for f in families}
    used = {f: sorted({i for i, _ in nearest[f].values()}) for f in families}
    pairs = served_cells(configs, families)
    train_jobs = [
        dict(config=c, family=f, stream="train", task_id=j, start=s)
        for c, f in pairs
        for j in used[f]
        for s in range(starts)
    ]
    with run.timed("GBO starts, training tasks"):
        cached_map(run_start, sorted(train_jobs, key=_cost), lambda j: _start_path(out, j), args.workers, "GBO starts")
    trained = optima(pd.DataFrame([json.loads(_start_path(out, j).read_text()) for j in train_jobs]))
    memo = trained.set_index(["config", "family", "task_id"]).state
    # every test task's starts: its test layouts, and the memorizer's layout (the optimum is the best of
    # the starts and of any better layout a method is placed at)
    test_jobs = [
        dict(config=c, family=f, stream="test", task_id=j, start=s)
        for c, f in pairs
        for j in tasks[f]
        for s in range(starts)
    ]
    test_jobs += [
        dict(config=c, family=f, stream="test", task_id=j, start=0, initial=memo[c, f, nearest[f][j][0]])
        for c, f in pairs
        for j in tasks[f]
    ]
    jobs = train_jobs + test_jobs
    with run.timed("GBO starts, test tasks"):
        cached_map(run_start, sorted(test_jobs, key=_cost), lambda j: _start_path(out, j), args.workers, "GBO starts")
    starts_df = pd.DataFrame([json.loads(_start_path(out, j).read_text()) for j in jobs])
    starts_df = starts_df.sort_values(["config", "family", "stream", "task_id", "kind", "start"]).reset_index(drop=True)
    starts_df.to_csv(out / "starts.csv", index=False)
    table = optima(starts_df)
    best = table.set_index(["config", "family", "stream", "task_id"]).state
    layouts = starts_df[starts_df.kind == "layout"]
    by_start = layouts.set_index(["config", "family", "stream", "task_id", "start"]).state

    learned = [m for m in cfg["methods"] if m in LEARNED]
    checkpoints = {}
    if learned:
        checkpoints = _models(run, configs, families, learned)
    sac = _sac(run, configs, families) if "sac" in cfg["methods"] else {}
    base = dict(ppw=cfg["ppw"], image_size=cfg["image_size"], actions=cfg["actions"], mpc=cfg["mpc"])
    rollouts = []
    for c, f in pairs:
        for j in tasks[f]:
            cell = dict(base, config=c, family=f, task_id=j)
            near = nearest[f][j][0]
            rollouts.append(dict(cell, method="optimum", layout=None, state=best[c, f, "test", j]))
            if "memorizer" in cfg["methods"]:
                rollouts.append(dict(cell, method="memorizer", layout=None, state=memo[c, f, near]))
            for i in range(cfg["layouts"]):
                if "random" in cfg["methods"]:
                    rollouts.append(dict(cell, method="random", layout=i))
                if "gbo" in cfg["methods"]:
                    rollouts.append(dict(cell, method="gbo", layout=i, state=by_start[c, f, "test", j, i]))
                for k, folder in sac.get((c, f), []):
                    rollouts.append(dict(cell, method="sac", layout=i, training_seed=k, model=folder))
                for m in learned:
                    for k, path, sha in checkpoints[f][(c, m)][: cfg["training_seeds"]]:
                        model = dict(training_seed=k, model=str(path), model_sha256=sha)
                        rollouts.append(dict(cell, method=m, layout=i, **model))
                for ctrl in cfg["controllers"]:
                    rollouts.append(dict(cell, method=controller_name(ctrl), layout=i, controller=ctrl))
    rollouts.sort(key=_cost)
    with run.timed("rollouts"):
        cached_map(run_one, rollouts, lambda j: _run_path(out, j), args.workers, "FDTD rollouts")
    runs = pd.DataFrame([json.loads(_run_path(out, j).read_text()) for j in rollouts])
    runs = runs.sort_values(["config", "family", "task_id", "method", "layout"], na_position="first")
    static = runs[runs.method == "optimum"].set_index(["config", "family", "task_id"]).metric
    table["metric_fdtd"] = [
        static.get((r.config, r.family, r.task_id), np.nan) if r.stream == "test" else np.nan
        for r in table.itertuples()
    ]
    table["nearest_train"] = [
        nearest[r.family][r.task_id][0] if r.stream == "test" else np.nan for r in table.itertuples()
    ]
    table["nearest_distance"] = [
        nearest[r.family][r.task_id][1] if r.stream == "test" else np.nan for r in table.itertuples()
    ]
    table.to_csv(out / "optima.csv", index=False)
    runs = ratios(runs, table)
    runs.to_csv(out / "runs.csv", index=False)
    summ = summary(runs, cfg["layouts"])
    summ.to_csv(out / "summary.csv", index=False)
    paired(runs).to_csv(out / "paired.csv", index=False)
    ratios_figure(summ, out / "ratios.png")
    run.write_results(
        test_tasks=cfg["test_tasks"],
        layouts=cfg["layouts"],
        starts=starts,
        separation=cfg["separation"],
        learned=learned,
        training_seeds=cfg["training_seeds"] if learned or sac else None,
        sac=cfg["sac"] if sac else None,
        controllers=cfg["controllers"],
        workers=args.workers,
        data={f: _data(cfg, f) for f in families} if learned else None,
    )
    print(summ.to_string(index=False))
    return summ


STUDY = Study(
    "generalization",
    __doc__,
    PRESETS,
    _run,
    render,
    result_files,
    options=_options,
    configure=_configure,
    overrides=dict(
        methods=f"subset of {list(METHODS)} (the optimum is always run: the reference of every ratio)",
        training_seeds="task-conditioned models trained per configuration, family and learned method",
        descent_episodes="episodes of a descent set per family joined to the learned models' data (0: none; "
        "a multiple of the 16 training tasks: one chain each)",
        configs=f"subset of {list(CONFIGS)}",
        families=f"subset of {list(FAMILY_NAMES)}",
        test_tasks="test tasks per family (0..N-1)",
        layouts="test layouts per task (0..N-1)",
        starts="GBO starts per task",
    ),
    workers="parallel GBO starts and rollouts (joblib)",
    # every start and rollout file is keyed by its cell, task, method and layout: a resume may ask for more
    resumable=("configs", "families", "methods", "test_tasks", "layouts", "starts", "training_seeds", "controllers"),
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
