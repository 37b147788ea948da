"""The environments of the benchmark in gymnasium's registry, under the namespace ``wavecontrol``.

Importing this module registers, for every configuration (``R``, ``P1``, ``P2``, ``P2s``, ``P4``,
``F2``) and task (``suppress``, ``focus``):

- ``wavecontrol/<config>-<task>-v0``: the paper's fixed task (the source at (-10, 0), the quadrant);
- ``wavecontrol/<config>-<family>-family-v0``: the task drawn per reset from that task family
  (:data:`control.families.FAMILIES`: ``suppress``, ``focus``, ``suppress_near``; the observation
  carries the task's parameters), for the configurations the family serves (none of its sources
  within reach of their cylinders: R's ring reaches the suppress family's sources right of the
  layouts, so R has only ``R-focus-family-v0``; ``suppress_near`` serves ``P2s`` only).

One string builds one, in any process, without importing anything first (gymnasium's
``"module:id"`` form)::

    env = gymnasium.make("control.registration:wavecontrol/P2-suppress-family-v0")
    envs = gymnasium.make_vec("control.registration:wavecontrol/P2-suppress-v0", num_envs=4,
                              vectorization_mode="async")

or, once ``import control.registration`` ran, ``gymnasium.make("wavecontrol/P2-suppress-v0")``.
Keyword arguments go to :class:`control.env.WaveEnv` (``points_per_wavelength``, ``image_size``, ...).
The episode is the world's 200 actions (gymnasium's ``max_episode_steps``). Registration lives
here, not in ``control/__init__``, so that importing ``control`` loads no gymnasium.
"""

from __future__ import annotations

import gymnasium

from .families import FAMILIES
from .scenarios import CONFIGURATIONS, WORLD, get_configuration
from .tasks import TASKS

__all__ = ["NAMESPACE", "ENV_IDS", "env_id", "make", "make_vec", "registered"]

NAMESPACE = "wavecontrol"
VERSION = 0


def env_id(config: str, task: str, family: bool = False) -> str:
    """The registered id of ``config`` and ``task`` (with ``family``, the variant of the family named
    ``task``: a task's own family, ``suppress`` or ``focus``, or another such as ``suppress_near``)."""
    return f"{NAMESPACE}/{config}-{task}{'-family' if family else ''}-v{VERSION}"


def _register() -> tuple:
    ids = []
    for config in CONFIGURATIONS:
        variants = [(task, task, None) for task in TASKS]
        # every family whose sources no layout of the configuration can reach
        variants += [(f.name, f.task, f.name) for f in FAMILIES.values() if f.serves(get_configuration(config))]
        for label, task, family in variants:
            name = env_id(config, label, family is not None)
            ids.append(name)
            if name in gymnasium.registry:
                continue
            gymnasium.register(
                id=name,
                entry_point="control.env:WaveEnv",
                kwargs=dict(config=config, task=task, family=family),
                max_episode_steps=WORLD.episode_actions,
            )
    return tuple(ids)


#: Every id this module registers.
ENV_IDS = _register()


def registered() -> list[str]:
    """The registered ids of the namespace (this module's and any a user added), sorted."""
    return sorted(k for k in gymnasium.registry if k.startswith(f"{NAMESPACE}/"))


def _check(env_id_: str) -> str:
    name = env_id_.split(":", 1)[-1]
    if name not in gymnasium.registry:
        raise ValueError(
            f"no environment {name!r} is registered; the registered wavecontrol environments are {registered()}"
        )
    return name


def make(env_id_: str, **options):
    """``gymnasium.make`` of a registered id (``options`` to :class:`control.env.WaveEnv`); an unknown
    id is a ValueError listing the registered ones."""
    return gymnasium.make(_check(env_id_), **options)


def make_vec(env_id_: str, num_envs: int, vectorization_mode: str = "async", **options):
    """``num_envs`` copies of a registered environment stepped together (``gymnasium.make_vec``):
    ``async`` runs each in its own process (one Numba thread each: set ``NUMBA_NUM_THREADS=1``
    before the first import on a small machine), ``sync`` one after another in this one."""
    if int(num_envs) < 1:
        raise ValueError(f"num_envs must be >= 1; got {num_envs}")
    return gymnasium.make_vec(_check(env_id_), num_envs=int(num_envs), vectorization_mode=vectorization_mode, **options)
