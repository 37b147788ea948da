"""Control speed: region energies, GBO multi-start, and the environment's step.

Run: ``make bench`` (or ``python benchmarks/bench_control.py [--repeat N] [--skip-gbo]``). Figures
are the best of N repeats in this run (the GBO multi-start is timed once per setting); ratios are
between figures of this run only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import best_time as best  # noqa: E402
from _machine import describe  # noqa: E402

import control  # noqa: E402
import scatter  # noqa: E402
from control.robot import Robot  # noqa: E402
from control.scenarios import WORLD  # noqa: E402
from scatter import _area_rule  # noqa: E402


def region_energy_rows(repeat):
    robot = Robot("P4")
    cyl = robot.cylinders(robot.config.initial_state(3))
    sol = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    scatter.region_energy(sol, WORLD.omega_region, gradient=True)  # compile
    pts, w = _area_rule.fluid_quadrature(cyl, WORLD.half_width, WORLD.wavelength / 16)
    t_solve = best(lambda: scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium), repeat)
    t_green = best(lambda: scatter.region_energy(sol, WORLD.omega_region), repeat)
    t_green_g = best(lambda: scatter.region_energy(sol, WORLD.omega_region, gradient=True), repeat)
    t_area = best(lambda: _area_rule.fluid_energy(sol, WORLD.half_width, WORLD.wavelength / 16), max(1, repeat // 2))
    t_area_g = best(
        lambda: (_area_rule.energy_gradient(sol, pts, 0.5 * w), _area_rule.moving_boundary_terms(sol)),
        max(1, repeat // 2),
    )
    return [
        ("P4 T-matrix solve (s)", t_solve),
        ("E_sc by Green's identity on dD (s)", t_green),
        ("E_sc + exact gradient, Green (s)", t_green_g),
        (f"E_sc by the area rule, lambda/16, {len(w)} nodes (s)", t_area),
        ("E_sc + gradient, area rule (s)", t_area_g),
        ("speed-up of the gradient, area / Green", t_area_g / t_green_g),
    ]


def gbo_rows(jobs_list):
    rows = []
    for task in ("suppress", "focus"):
        for jobs in jobs_list:
            t = time.perf_counter()
            res = control.optimize_layouts("P4", task, seeds=range(12), n_jobs=jobs)
            wall = time.perf_counter() - t
            rows.append((f"GBO P4 {task}, 12 starts, {jobs} job(s) (s)", wall))
            rows.append((f"  evaluations per start, mean ({task})", float(np.mean([r.evaluations for r in res]))))
    return rows


def env_rows(repeat):
    env = control.make_env("P2", "suppress")
    policy = control.RandomPolicy(env.action_space, seed=0)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(env.robot.size))
    t_static = best(lambda: env.step(np.zeros(env.robot.size)), repeat * 4)
    t_random = best(lambda: env.step(0.2 * policy.act()), repeat * 4)
    proj = control.ActionProjector("P4")
    d = np.array([0.0, 0.0, 2.2, 0.0, -4.0, 4.0, 4.0, 4.0])
    a = np.array([250.0, 0, -250.0, 0, 0, 0, 0, 0])
    t_proj = best(lambda: proj.project(d, a), repeat * 4)
    t = time.perf_counter()
    control.evaluate(env, policy, run=0)
    episode = time.perf_counter() - t
    return [
        (f"env step, P2 at {env.grid.n}^2 cells, held still (s)", t_static),
        ("env step, moving (s)", t_random),
        ("action projection through the QP, P4 (s)", t_proj),
        ("random-policy episode, P2, 200 actions (s)", episode),
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-gbo", action="store_true")
    args = ap.parse_args(argv)
    print(f"machine: {describe()}")
    rows = region_energy_rows(args.repeat)
    if not args.skip_gbo:
        rows += gbo_rows([1, 2])
    rows += env_rows(args.repeat)
    print(pd.DataFrame(rows, columns=["figure", "value"]).to_markdown(index=False, floatfmt=".4g"))


if __name__ == "__main__":
    main()
