"""FDTD episodes of a data policy, generated in parallel (joblib or Dask) and resumable.

    python -m learning generate --config R --out DIR [--quick | --full] [--episodes N] [--seed S]
        [--workers W] [--scheduler ADDRESS] [--image-size S] [--ppw P] [--stream train|validation|test]
        [--policy travel_hold|random|descent [--tasks T ...] [--chains C] [--descent KEY=VALUE ...]]
        [--family suppress|focus]

Layouts and actions come from the named stream (default ``train``; ``test`` only for episodes that
evaluate a model); run the same command again after an interruption. The data policies
(:data:`POLICIES`) run the environment of :mod:`control`, and two of them a trained model's planner
or goal search (:func:`learning.load_model`); the episodes are written in the format of
:mod:`learning.datasets`. With ``--family`` each episode draws its task (source, region) from a task
family (:func:`episode_task`) and records it.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import numbers
import os
import time
from pathlib import Path

import numpy as np

from common.parallel import map_tasks
from common.progress import progress_bar
from common.provenance import versions
from control import (
    DescentPolicy,
    ExploringPolicy,
    GoalSearch,
    RandomPolicy,
    RandomShootingMPC,
    TravelHoldPolicy,
    get_task,
    make_env,
)
from control.families import get_family
from control.scenarios import check_stream, get_configuration, stream_rng

from .checkpoints import load_model
from .datasets import DATASET_VERSION, FIELDS, episode_chain, episode_path, gather_shard, shard_path, write_episode

__all__ = [
    "generate_dataset",
    "POLICIES",
    "FAMILY_POLICIES",
    "check_policy",
    "descent_settings",
    "episode_task",
    "SIZES",
]

#: The ``--quick`` and ``--full`` sizes of ``python -m learning generate``.
SIZES = {"quick": dict(episodes=48, image_size=64, ppw=12.0), "full": dict(episodes=400, image_size=128, ppw=20.0)}


def _make_env(spec):
    family = spec.get("family")  # a family dataset: its task's environment, the task drawn per episode
    return make_env(
        spec["config"],
        "suppress" if family is None else get_family(family).task,
        image_size=spec["image_size"],
        frames=spec["frames"],
        points_per_wavelength=spec["points_per_wavelength"],
        episode_actions=spec["actions"],
        **({} if family is None else {"family": family}),
    )


#: How a family dataset chooses each episode's task (recorded in its ``dataset.json``).
TASK_CHOICE = "episode e: task e mod count of the stream's tasks"
#: The data policies a family dataset runs (the others plan for one fixed task). A family's descent
#: chain ``c`` improves training task ``c mod count`` (its measured signal: the task's ``E_sc``, or
#: ``E_focus`` over the task's own region), so ``chains`` is a multiple of the stream's task count.
FAMILY_POLICIES = ("random", "travel_hold", "descent")


def episode_task(spec: dict, episode: int):
    """The :class:`control.families.TaskSpec` of episode ``episode`` of a family dataset: task
    ``episode mod count`` of the family's tasks of the dataset's stream (``train``: the training
    tasks; ``validation``: the validation tasks; ``test``, for episodes that evaluate a model: the
    held-out test tasks), so that every task recurs every ``count`` episodes and a dataset's first
    ``n`` episodes are those of a shorter run."""
    family = get_family(spec["family"])
    return family.get(spec["stream"], _task_index(spec, episode))


def _task_index(spec: dict, episode: int) -> int:
    return int(episode) % get_family(spec["family"]).count(spec["stream"])


#: The data policies (``policy`` of a dataset's specification): ``random`` uniform actions
#: (:class:`control.RandomPolicy`), ``travel_hold`` random walks alternating with trips to random
#: feasible layouts that are then held (:class:`control.TravelHoldPolicy`), ``on_policy`` a trained
#: model's random-shooting MPC with exploration noise (:class:`control.ExploringPolicy`; the
#: dataset's ``policy_options``: ``model`` (a checkpoint), ``exploration`` (std, share of the
#: speed limit), ``mpc`` (:class:`control.RandomShootingMPC` options), ``tasks`` (episode e plans
#: for ``tasks[e % len(tasks)]``)), ``goal_path`` an active round's travel-hold episodes whose trips
#: go first through the layouts a trained model's goal search moves through from the episode's start
#: (:meth:`control.GoalSearch.path` on the model alone, for ``tasks[e % len(tasks)]``, ``searches``
#: searches of ``samples`` layouts), then about the last of them (``spread``, share of the bounds'
#: width; :class:`control.TravelHoldPolicy`): the data where the model's preferences are checked;
#: ``descent`` chains of held layouts where each hold's **measured** steady signal decides the next
#: (a (1+1) evolution strategy, :class:`control.DescentPolicy`; no model, no T-matrix): options
#: ``tasks`` and ``chains`` (chain c improves ``tasks[c % len(tasks)]``), and optionally the
#: policy's ``hold``, ``measure``, ``warmup``, ``step``, ``min_step``, ``max_step``, ``patience``.
#: Episode ``e`` is segment ``e // chains`` of chain ``e % chains``: it starts at the incumbent (and
#: with the step) the chain's previous episode ``e - chains`` ended with, recorded in that episode
#: (``chain`` attribute; each hold's layout, measured value and verdict in ``hold_*``). With
#: ``migrate`` = m > 0 (default 0) the chains exchange layouts (:class:`control.DescentPolicy`,
#: step 5): an episode of segment s >= 1 first tries the incumbents of m other chains of the same
#: task kind as they ended segment s - 1 (those not at its own incumbent), so every segment waits for
#: the whole segment before it. Which m: ``migrate_from`` (a key of ``MIGRANTS``).
POLICIES = ("random", "travel_hold", "on_policy", "goal_path", "descent")
#: The orders of the other chains a migrating chain takes its m migrants from (``migrate_from``):
#: ``best``, the best measured values first; ``nearest`` (a family's), the chains whose tasks are
#: nearest in task distance first (:meth:`control.families.TaskSpec.distance`; nearby tasks share
#: their optima, as the memorizer baseline shows), the best value among equals.
MIGRANTS = ("best", "nearest")
#: The options each configurable policy needs.
_NEEDS = {
    "on_policy": ("model", "exploration", "mpc", "tasks"),
    "goal_path": ("model", "tasks", "searches", "samples", "spread"),
    "descent": ("tasks", "chains"),
}
#: The descent policy's optional settings (:class:`control.DescentPolicy`).
DESCENT_SETTINGS = ("hold", "measure", "warmup", "step", "min_step", "max_step", "patience")
#: The descent dataset's optional settings of how its chains go on (``migrate``, ``migrate_from``:
#: see ``POLICIES``).
CHAIN_SETTINGS = ("migrate", "migrate_from")
_MODELS = {}  # checkpoint path -> loaded model, per process


def descent_settings(items) -> dict:
    """The descent settings of ``KEY=VALUE`` command-line items, typed: ``step``, ``min_step`` and
    ``max_step`` shares of the width (float), ``migrate_from`` a name, the others whole numbers
    (whether each is known and possible is the dataset's own check)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--descent takes KEY=VALUE settings; got {item!r}")
        if key == "migrate_from":
            out[key] = value
            continue
        try:
            out[key] = float(value) if key in ("step", "min_step", "max_step") else int(value)
        except ValueError:
            raise ValueError(f"--descent {key} takes a number; got {value!r}") from None
    return out


def check_policy(policy: str) -> str:
    """``policy`` if it names a data policy of ``POLICIES``; otherwise a ValueError listing them."""
    if policy not in POLICIES:
        raise ValueError(f"unknown data policy {policy!r}; valid policies are {list(POLICIES)}")
    return policy


def _policy(env, spec, episode: int = 0, state=None):
    name = spec.get("policy", "random")
    if name == "random":
        return RandomPolicy(env.action_space, seed=spec["seed"], stream=spec["stream"])
    if name == "travel_hold":
        return TravelHoldPolicy(env.config, seed=spec["seed"], stream=spec["stream"])
    import torch

    opts = spec["policy_options"]
    if opts["model"] not in _MODELS:
        torch.set_num_threads(1)  # one thread per worker process
        _MODELS[opts["model"]] = load_model(opts["model"], spec["config"])
    task = opts["tasks"][episode % len(opts["tasks"])]
    if name == "goal_path":
        model = _MODELS[opts["model"]]
        rng = stream_rng("policy", spec["stream"], spec["seed"], int(episode), 3)  # apart from the other draws
        with torch.no_grad():
            path = GoalSearch(samples=opts["samples"]).path(
                model, get_task(task), env.robot, rng, float(model.reference_energy), state, opts["searches"]
            )
        return TravelHoldPolicy(
            env.config,
            seed=spec["seed"],
            stream=spec["stream"],
            goals=path[1:] if len(path) > 1 else path,
            spread=opts["spread"],
        )
    planner = RandomShootingMPC(
        _MODELS[opts["model"]], task, env.robot, seed=spec["seed"], stream=spec["stream"], **opts["mpc"]
    )
    return ExploringPolicy(planner, env.robot, opts["exploration"], seed=spec["seed"], stream=spec["stream"])


def _descent_policy(config, spec, episode: int, chain=None):
    """The descent policy of episode ``episode`` (chain ``episode % chains``), carrying ``chain``."""
    opts = spec["policy_options"]
    task = opts["tasks"][(episode % opts["chains"]) % len(opts["tasks"])]
    settings = {k: opts[k] for k in DESCENT_SETTINGS if k in opts}
    return DescentPolicy(config, task, seed=spec["seed"], stream=spec["stream"], chain=chain, **settings)


def _descent_options(options: dict, actions: int, stream: str) -> dict:
    """The checked options of a descent dataset: whole ``chains`` >= 1, known tasks and settings, a
    first hold and a measured candidate that fit in an episode of ``actions`` actions."""
    valid = _NEEDS["descent"] + DESCENT_SETTINGS + CHAIN_SETTINGS
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise ValueError(f"unknown descent options {unknown}; valid options are {list(valid)}")
    chains = options["chains"]
    if isinstance(chains, bool) or not isinstance(chains, numbers.Integral) or chains < 1:
        raise ValueError(f"a descent dataset needs a whole number of chains >= 1; got chains = {chains!r}")
    if "migrate" in options:
        m = options["migrate"]
        if isinstance(m, bool) or not isinstance(m, numbers.Integral) or not 0 <= m < chains:
            raise ValueError(
                f"migrate is how many other chains' incumbents an episode tries first: a whole number in [0, "
                f"chains - 1 = {chains - 1}]; got migrate = {m!r}"
            )
    tasks = list(options["tasks"])
    if not tasks:
        raise ValueError("a descent dataset needs at least one task to improve; got tasks = []")
    for t in tasks:
        get_task(t)
    settings = {k: options[k] for k in DESCENT_SETTINGS if k in options}
    probe = DescentPolicy(
        "P1", tasks[0], stream=stream, **settings
    )  # the policy's own checks (none depends on the configuration)
    if probe.warmup + probe.hold > actions:
        raise ValueError(
            f"an episode of {actions} actions holds no measured candidate after its first hold: warmup "
            f"{probe.warmup} + hold {probe.hold} actions exceed it; shorten them or lengthen the episodes"
        )
    if options.get("migrate_from", "best") not in MIGRANTS:
        raise ValueError(f"unknown migrate_from {options['migrate_from']!r}; valid orders are {list(MIGRANTS)}")
    out = dict(options, chains=int(chains), tasks=tasks)
    if "migrate" in out:
        out["migrate"] = int(out["migrate"])
    return out


def _check_family_descent(family, options: dict, stream: str) -> None:
    """A family's descent chains each keep one task: the family's task kind, ``chains`` a multiple of
    the stream's task count (episode ``e`` runs task ``e mod count`` and continues chain ``e mod
    chains``)."""
    if options["tasks"] != [family.task]:
        raise ValueError(
            f"a descent dataset of family {family.name!r} improves the family's {family.task!r} signal on each "
            f"of its tasks; got tasks = {options['tasks']!r}: pass tasks = [{family.task!r}]"
        )
    count = family.count(stream)
    if options["chains"] % count:
        raise ValueError(
            f"family {family.name!r} has {count} {stream} tasks and chain c improves task c mod {count}: chains must "
            f"be a multiple of {count} so that every episode of a chain runs its task; got chains = {options['chains']}"
        )


def _policy_options(policy: str, options: dict | None, actions: int = 0, stream: str = "train"):
    """The checked ``policy_options`` of a configurable dataset (a model's SHA-256 added)."""
    if policy not in _NEEDS:
        if options:
            raise ValueError(
                f"policy_options are for the configurable data policies {list(_NEEDS)}; the {policy!r} policy takes none"
            )
        return None
    need = _NEEDS[policy]
    if not options or any(k not in options for k in need):
        raise ValueError(
            f"the {policy} data policy needs policy_options with {list(need)}; got {sorted(options or {})}"
        )
    if policy == "descent":
        return _descent_options(options, actions, stream)
    model = Path(options["model"])
    if not model.exists():
        raise FileNotFoundError(f"the {policy} data policy's model {model} does not exist")
    for t in options["tasks"]:
        get_task(t)
    if policy == "goal_path":  # the owners' checks, here before any episode runs in a worker
        GoalSearch(samples=options["samples"])  # its own check of the sample count
        GoalSearch.checked_searches(options["searches"])
        TravelHoldPolicy.checked_spread(options["spread"], with_goals=True)
    sha = hashlib.sha256(model.read_bytes()).hexdigest()
    return dict(options, model=str(model.resolve()), model_sha256=sha, tasks=list(options["tasks"]))


def _chain_before(folder: Path, spec, episode: int) -> dict | None:
    """The chain state a descent episode starts from: what episode ``episode - chains`` ended with
    (None for a chain's first episode)."""
    chains = spec["policy_options"]["chains"]
    if episode < chains:
        return None
    before = episode - chains
    chain = _finished_chain(folder, episode, before)
    migrate = spec["policy_options"].get("migrate", 0)
    if migrate:
        # the incumbents the other chains of the same task kind ended the last segment with, in the
        # order of MIGRANTS, none at this chain's own incumbent
        tasks = spec["policy_options"]["tasks"]
        c, start = episode % chains, before - before % chains
        kind = tasks[c % len(tasks)]
        own = np.asarray(chain["incumbent"], float)
        others = [(j, _finished_chain(folder, episode, start + j)) for j in range(chains) if j != c]
        others = [
            (j, o)
            for j, o in others
            if tasks[j % len(tasks)] == kind and np.max(np.abs(np.asarray(o["incumbent"], float) - own)) > 1e-9
        ]
        nearest = spec["policy_options"].get("migrate_from") == "nearest"
        distance = lambda j: episode_task(spec, c).distance(episode_task(spec, j)) if nearest else 0.0  # noqa: E731
        others.sort(key=lambda jo: (distance(jo[0]), get_task(kind).objective(jo[1]["value"])))  # stable
        chain = dict(chain, migrants=[o["incumbent"] for _, o in others[:migrate]])
    return chain


def _finished_chain(folder: Path, episode: int, before: int) -> dict:
    """The chain record descent episode ``before`` ended with, which ``episode`` needs."""
    path = episode_path(folder, before)
    if not path.exists():
        raise FileNotFoundError(f"descent episode {episode} continues episode {before}, which {path} should hold")
    return episode_chain(folder, before)


def _run_episode(env, spec, episode, folder: Path | None = None):
    # episode e of a dataset of seed s: layout e of the family s of its stream, actions of the
    # same family of the policy stream (never the test stream's, which evaluations draw from); a
    # descent episode: its chain's incumbent, the chain's first one layout (chain) of that family
    descent = spec.get("policy") == "descent"
    if descent:
        chain = _chain_before(folder, spec, episode)
        chains = spec["policy_options"]["chains"]
        state = (
            env.config.initial_state(episode % chains, spec["stream"], seed=spec["seed"])
            if chain is None
            else np.asarray(chain["incumbent"], float)
        )
    else:
        state = env.config.initial_state(episode, spec["stream"], seed=spec["seed"])
    if spec.get("family") is not None:
        # the episode's task bound first, so that the policy sees its world (a descent chain e mod
        # chains keeps task e mod count: chains is a multiple of it); episode_task(spec, episode)
        task = dict(task=_task_index(spec, episode), task_stream=spec["stream"])
        obs, info = env.reset(options={"state": state, **task})
    policy = _descent_policy(env.config, spec, episode, chain) if descent else _policy(env, spec, episode, state)
    policy.reset(episode)
    if spec.get("family") is None:
        obs, info = env.reset(options={"state": state})
    out = {k: [] for k in FIELDS}
    out["images"].append(obs["image"])
    out["states"].append(obs["state"])
    for _ in range(spec["actions"]):
        obs, _, _, _, info = env.step(policy.act(obs, info))
        out["images"].append(obs["image"])
        out["states"].append(obs["state"])
        out["actions"].append(info["action"])
        out["projected"].append(info["projected"])
        for k in ("times", "E_sc", "E_focus", "E_inc"):
            out[k].append(info[k])
    data = {k: np.asarray(v) for k, v in out.items()}
    if spec.get("family") is not None:  # the episode's task: (6,) float64 (xs, ys, x_min, x_max, y_min, y_max) m
        data["task"] = env.task_spec.vector()
    if getattr(policy, "name", None) == "descent":  # the chain's holds and where it goes on from
        recs = policy.records
        data["hold_states"] = np.array([r["state"] for r in recs]).reshape(-1, env.robot.size)
        data["hold_values"] = np.array([r["value"] for r in recs], float)
        data["hold_accepted"] = np.array([r["accepted"] for r in recs], bool)
        data["hold_kinds"] = np.array([r["kind"] for r in recs], dtype="S9")
        data["chain"] = dict(policy.chain(), task=policy.task.name)
        if chain is not None and chain.get("migrants"):  # the other chains' layouts it was handed
            data["chain"]["migrants"] = chain["migrants"]
    return data


def _worker(spec: dict, folder: str, worker: int, episodes: list[int], progress: bool = False, now=None) -> str:
    """Generate the missing episodes of one worker and gather them into its shard; with ``now`` (a
    part of ``episodes``: one segment of migrating chains) generate those alone and gather nothing."""
    folder = Path(folder)
    shard = shard_path(folder, worker)
    if shard.exists():
        return str(shard)
    env = None
    todo = episodes if now is None else now
    bar = progress_bar(progress and worker == 0, len(todo), f"{spec['config']} episodes (worker 0)", "episode")
    for e in todo:
        if not episode_path(folder, e).exists():
            env = env or _make_env(spec)
            write_episode(folder, e, _run_episode(env, spec, e, folder))
        bar.update(1)
    bar.close()
    return str(shard) if now is not None else str(gather_shard(folder, worker, spec, episodes))


def _plan_worker(spec: dict, folder: str, plan: dict, progress: bool, worker: int, segment=None) -> str:
    """Worker ``worker``'s share of ``plan`` (its episodes) generated into its shard, or with
    ``segment`` (migrating chains) its episodes of that segment alone."""
    if segment is None:
        return _worker(spec, folder, worker, plan[worker], progress)
    chains = spec["policy_options"]["chains"]
    now = [e for e in plan[worker] if e // chains == segment]
    return _worker(spec, folder, worker, plan[worker], progress, now)


def _spec(config, episodes, seed, image_size, frames, ppw, actions, workers, stream, policy, options=None, family=None):
    cfg = get_configuration(config)
    check_stream(stream)
    check_policy(policy)
    if family is not None:
        family = get_family(family)
        family.check_configuration(cfg)
        if policy not in FAMILY_POLICIES:
            raise ValueError(
                f"a family dataset runs the data policies {list(FAMILY_POLICIES)} (the {policy!r} policy plans for "
                f"one fixed task); got policy {policy!r} with family {family.name!r}"
            )
    if policy == "descent" and stream == "test":
        raise ValueError(
            "a descent dataset is training data: its stream must be 'train' or 'validation', never 'test' "
            "(every reported evaluation draws its layouts from it)"
        )
    options = _policy_options(policy, options, actions or cfg.world.episode_actions, stream)
    if family is not None and policy == "descent":
        _check_family_descent(family, options, stream)
    if policy == "descent" and family is None and options.get("migrate_from") == "nearest":
        raise ValueError(
            "migrate_from='nearest' orders the other chains by their tasks' distance: a task family's descent set "
            "(family=...); the fixed task's chains take migrate_from='best'"
        )
    env = _make_env(
        dict(
            config=config,
            image_size=image_size,
            frames=frames,
            points_per_wavelength=ppw,
            actions=actions,
            **({} if family is None else {"family": family.name}),
        )
    )  # warms the incident cache
    return dict(
        dataset_version=DATASET_VERSION,
        config=cfg.name,
        episodes=int(episodes),
        seed=int(seed),
        image_size=int(image_size),
        frames=int(frames),
        points_per_wavelength=float(ppw),
        actions=int(env.episode_actions),
        steps_per_action=int(env.steps_per_action),
        dt=float(env.grid.dt),
        frame_steps=int(env.frame_steps),
        state_size=int(cfg.state_size),
        workers=int(workers),
        policy=policy,
        **({"policy_options": options} if options else {}),
        stream=stream,
        **({} if family is None else {"family": family.name, "task_choice": TASK_CHOICE}),
        world=repr(cfg.world),
        versions=versions(),
    )


def generate_dataset(
    config: str,
    out,
    episodes: int,
    *,
    seed: int = 0,
    image_size: int = 64,
    frames: int = 3,
    points_per_wavelength: float = 20.0,
    actions: int | None = None,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = True,
    stream: str = "train",
    policy: str = "random",
    policy_options: dict | None = None,
    family=None,
) -> list[Path]:
    """Generate (or resume) a dataset of episodes of ``config`` in folder ``out``.

    Args:
        config: configuration name.
        out: dataset folder (created; an existing one must hold the same specification).
        episodes: number of episodes; episode e starts from layout e of family ``seed`` of the layout
            ``stream`` and draws its random actions from the same family of the policy stream.
        image_size, frames, points_per_wavelength, actions: environment options (actions default 200).
        workers: shards (and parallel processes); each process runs the FDTD on one thread. A
            resumed dataset keeps the shards it was started with (episode ``e`` is the same
            whatever the sharding); ``workers`` then sets only how many processes run them.
        scheduler: address of a Dask distributed scheduler (default ``$WAVECONTROL_SCHEDULER``);
            without one, joblib runs the workers locally.
        stream: the named stream of layouts and actions (:data:`control.scenarios.STREAMS`):
            ``train`` (default) or ``validation`` for training data; ``test`` only for held-out
            episodes that evaluate a model (a model trained on them is refused by the studies).
        policy: the data policy, one of ``POLICIES``.
        policy_options: the ``on_policy`` policy's options (``POLICIES``); None for the others.
        family: None (the paper's fixed task) or a task family (:data:`control.families.FAMILIES` key
            or object): each episode then runs in the family's environment with the task
            :func:`episode_task` (episode ``e``: task ``e mod count`` of the family's tasks of
            ``stream``: training, validation or, for evaluation episodes, test tasks), its task vector recorded in the episode (``task``,
            (6,) float64 m; :mod:`learning.datasets`) and the family's name in ``dataset.json``
            (``family``; the resume check covers it). Family datasets run the ``random``,
            ``travel_hold`` and ``descent`` policies (:data:`FAMILY_POLICIES`; a descent chain keeps
            one task: ``tasks = [family.task]``, ``chains`` a multiple of the stream's task count).

    Returns:
        the shard paths.
    """
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise ValueError(f"workers must be a positive integer (processes and shards); got {workers!r}")
    out = Path(out)
    (out / "episodes").mkdir(parents=True, exist_ok=True)
    grid = (image_size, frames, points_per_wavelength, actions)
    spec = _spec(config, episodes, seed, *grid, workers, stream, policy, policy_options, family)
    meta = out / "dataset.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        # the shards are how the episodes are filed, not what they hold: a resume keeps the old ones
        spec["workers"] = old.get("workers", spec["workers"])
        keys = list(spec) + ["family"] * ("family" not in spec)  # a family on either side only is another dataset
        diff = [k for k in keys if k not in ("versions",) and old.get(k) != spec.get(k)]
        if diff:
            raise ValueError(
                f"{meta} describes another dataset: {', '.join(f'{k}: {old.get(k)!r} here, {spec.get(k)!r} asked' for k in diff)}; "
                "choose another folder or the same options"
            )
    if policy == "descent" and spec["policy_options"]["chains"] % spec["workers"]:
        raise ValueError(
            f"the {spec['workers']} shards (workers) must divide the {spec['policy_options']['chains']} chains: a "
            "chain's episodes run in order in one worker; choose workers among the divisors of chains"
        )
    if not meta.exists():
        meta.write_text(json.dumps(spec, indent=2))
    plan = {w: list(range(w, episodes, spec["workers"])) for w in range(spec["workers"])}
    jobs = min(int(workers), len(plan))
    # a resume of a finished dataset generates nothing: its record keeps the time the episodes took
    finished = all(shard_path(out, w).exists() for w in plan)
    scheduler = scheduler or os.environ.get("WAVECONTROL_SCHEDULER")
    start = time.perf_counter()
    if finished:  # nothing to run: no process pool to start
        shards = [str(shard_path(out, w)) for w in plan]
    else:  # here, in joblib processes with one Numba thread each, or on the Dask cluster
        work = functools.partial(_plan_worker, spec, str(out), plan, progress and not scheduler)
        if (spec.get("policy_options") or {}).get("migrate"):  # a segment needs the whole one before it
            chains = spec["policy_options"]["chains"]
            for segment in range(-(-episodes // chains)):
                list(map_tasks(functools.partial(work, segment=segment), list(plan), jobs, scheduler))
        done = dict(map_tasks(work, list(plan), jobs, scheduler))
        shards = [done[w] for w in plan]
    if not finished:
        spec_done = json.loads(meta.read_text())
        spec_done["generation_wall_s"] = spec_done.get("generation_wall_s", 0.0) + time.perf_counter() - start
        meta.write_text(json.dumps(spec_done, indent=2))
    return [Path(s) for s in shards]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", required=True)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--quick", action="store_const", dest="size", const="quick")
    ap.add_argument("--full", action="store_const", dest="size", const="full")
    ap.add_argument("--episodes", type=int)
    ap.add_argument("--image-size", type=int)
    ap.add_argument("--ppw", type=float)
    ap.add_argument("--seed", type=int, default=0, help="family of the stream's layouts and actions")
    ap.add_argument("--stream", default="train", help="layout and action stream: train, validation or test")
    ap.add_argument("--policy", default="travel_hold", help="data policy: travel_hold, random or descent")
    ap.add_argument(
        "--tasks", nargs="+", default=["suppress", "focus"], help="descent: chain c improves tasks[c % len]"
    )
    ap.add_argument("--chains", type=int, default=None, help="descent: chains (episode e continues chain e % chains)")
    ap.add_argument(
        "--descent",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="descent settings: hold, measure, warmup, patience (actions), step, min_step, max_step (shares of the "
        "width), migrate (other chains' incumbents an episode tries first)",
    )
    ap.add_argument(
        "--family", default=None, help="task family (control.families.FAMILIES): episode e runs task e mod count"
    )
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (or $WAVECONTROL_SCHEDULER)")
    args = ap.parse_args(argv)
    size = SIZES[args.size or "quick"]
    options = None
    if args.policy == "descent":
        options = dict(tasks=args.tasks, chains=args.chains if args.chains is not None else 2)
        try:
            options.update(descent_settings(args.descent))
        except ValueError as err:
            ap.error(str(err))
    elif args.chains is not None or args.descent:
        ap.error("--chains and --descent are settings of --policy descent")
    shards = generate_dataset(
        args.config,
        args.out,
        args.episodes or size["episodes"],
        seed=args.seed,
        image_size=args.image_size or size["image_size"],
        points_per_wavelength=args.ppw or size["ppw"],
        workers=args.workers,
        scheduler=args.scheduler,
        stream=args.stream,
        policy=args.policy,
        policy_options=options,
        family=args.family,
    )
    print("\n".join(str(s) for s in shards))


if __name__ == "__main__":
    main()
