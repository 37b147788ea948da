"""The common evaluation runner: a policy for one episode from a seeded layout, as tidy frames."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from common.progress import progress_bar

__all__ = ["Rollout", "evaluate"]


@dataclass
class Rollout:
    """One episode.

    Attributes:
        row: the tidy record ``config, task, method, seed, metric`` (the steady-state mean of the
            task's signal over ``window``, by default 0.10-0.20 s, Pa^2 m^2) plus ``E_sc``, ``E_focus`` steady means, the
            number of projected actions, the wall time and the planning time per action.
        series: per FDTD step ``time`` (s), ``E_sc``, ``E_focus``, ``E_inc`` (Pa^2 m^2), ``action``
            (index of the action interval).
        states: (actions + 1, n) robot states; ``actions``: (actions, n) executed actions, m/s.
    """

    row: dict
    series: pd.DataFrame
    states: np.ndarray
    actions: np.ndarray

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame([self.row])


def evaluate(
    env,
    policy,
    run: int,
    *,
    method: str | None = None,
    initial_state=None,
    actions: int | None = None,
    progress: bool = False,
    frame_callback=None,
    window=None,
    stream: str = "test",
    task=None,
) -> Rollout:
    """Run ``policy`` in ``env`` for ``actions`` actions (default the episode's 200) from layout
    ``run`` of the layout ``stream`` (or ``initial_state``) and measure the steady-state metric.

    Args:
        env: a :class:`control.WaveEnv`.
        policy: an object with ``act(obs, info)`` (and optionally ``reset(run)``).
        run: run index; run i starts from the i-th layout of ``stream`` (docs/scenarios.md: the test
            stream for every reported evaluation; ``validation`` for tuning).
        method: name in the tidy row (default ``policy.name``).
        frame_callback: called as ``frame_callback(env, step)`` after each action (animations).
        window: (t0, t1) s of the steady-state metric (default the world's 0.10-0.20 s).
        task: a family environment's task: the index of one of the family's ``stream`` tasks or a
            :class:`control.families.TaskSpec` (the row then records ``task_id`` and the task's
            ``source_x``, ``source_y`` and region, m).
    """
    n_actions = env.episode_actions if actions is None else int(actions)
    options = {"run": int(run), "stream": stream} if initial_state is None else {"state": initial_state}
    chosen = task
    if chosen is not None:
        options.update(task=chosen, task_stream=stream)
    obs, info = env.reset(seed=int(run), options=options)
    if hasattr(policy, "reset"):
        policy.reset(int(run))
    parts, states, acts = [], [obs["state"].copy()], []
    planning, projected = 0.0, 0
    start = time.perf_counter()
    bar = progress_bar(progress, n_actions, f"{env.config.name} {env.task.name} run {run}", "action", leave=False)
    for i in range(n_actions):
        t0 = time.perf_counter()
        action = policy.act(obs, info)
        planning += time.perf_counter() - t0
        obs, reward, terminated, truncated, info = env.step(action)
        parts.append(
            pd.DataFrame(
                {
                    "time": info["times"],
                    "E_sc": info["E_sc"],
                    "E_focus": info["E_focus"],
                    "E_inc": info["E_inc"],
                    "action": i,
                }
            )
        )
        states.append(obs["state"].copy())
        acts.append(info["action"])
        projected += bool(info["projected"])
        if frame_callback is not None:
            frame_callback(env, i)
        bar.update(1)
        if terminated or truncated:
            break
    bar.close()
    series = pd.concat(parts, ignore_index=True)
    task = env.task
    window = env.world.steady_window if window is None else tuple(window)
    signal = series[task.column]
    row = {
        "config": env.config.name,
        "task": task.name,
        "method": method or getattr(policy, "name", "policy"),
        "seed": int(run),
        "metric": task.metric(series["time"], signal, window),
        "E_sc": task.metric(series["time"], series["E_sc"], window),
        "E_focus": task.metric(series["time"], series["E_focus"], window),
        "projected": projected,
        "actions": len(acts),
        "wall_s": time.perf_counter() - start,
        "plan_s_per_action": planning / max(1, len(acts)),
    }
    if getattr(env, "family", None) is not None:
        spec = env.task_spec
        row["family"] = env.family.name
        row["task_id"] = int(chosen) if isinstance(chosen, (int, np.integer)) else None
        row.update(zip(("source_x", "source_y", "region_x0", "region_x1", "region_y0", "region_y1"), spec.vector()))
    return Rollout(row, series, np.array(states), np.array(acts))
