"""FDTD speed: stencil throughput against this machine's memory bandwidth, and one robot episode.

Run: ``make bench`` (or ``python benchmarks/bench_fdtd.py [--quick]``). Every figure and ratio is
measured in this run.

- Throughput in cell-updates per second (one cell-update = the velocity and pressure updates of one
  cell for one step) on 256^2, 512^2 and 1024^2 grids, beside the bandwidth bound
  ``copy bandwidth / bytes per cell-update``. The bytes are those the update must move at least
  once per step in float32: velocity sweep p (read twice, once per axis), vx and vy (read+write),
  bx and by (read); pressure sweep vx and vy (read), p (read+write), K (read) and the incident frame
  (read): 13 words = 52 B. The copy bandwidth is measured with a 256 MB ``np.copyto`` (read + write).
- One 0.2 s episode of configuration P2 (default grid, 8,200 steps), random actions held for 1 ms
  with the cylinders moving continuously, energies every step, incident field cached.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import describe  # noqa: E402

from control.scenarios import WORLD, get_configuration  # noqa: E402
from scatter.fdtd import GaussianSource, Grid, Simulation  # noqa: E402
from scatter.fdtd.incident import IncidentField  # noqa: E402

BYTES_PER_CELL = 13 * 4


def copy_bandwidth(repeat: int = 5) -> float:
    """Best of ``repeat`` 256 MB copies, in bytes/s counting read and write."""
    a = np.ones(64 * 1024 * 1024, np.float32)
    b = np.empty_like(a)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t)
    return 2 * a.nbytes / best


def throughput(n: int, steps: int, repeat: int = 3) -> float:
    """Cell-updates per second of a homogeneous n x n grid (20-cell PML), best of ``repeat``."""
    base = Grid.from_world(WORLD)
    grid = Grid(
        dx=base.dx,
        dt=base.dt,
        n_omega=n - 40,
        n_pml=20,
        half_width=(n - 40) * base.dx / 2,
        frequency=base.frequency,
        steps_per_period=base.steps_per_period,
        c_max=base.c_max,
    )
    src = GaussianSource((0.0, 0.0), 0.3, 1.0, WORLD.frequency)
    sim = Simulation(grid, WORLD.medium, src)
    sim.run(5)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        sim.run(steps)
        best = min(best, time.perf_counter() - t)
    return n * n * steps / best


def episode(seed: int = 0) -> tuple[float, int]:
    grid = Grid.from_world(WORLD)
    src = GaussianSource(WORLD.source_position, WORLD.source_width, WORLD.source_amplitude, WORLD.frequency)
    inc = IncidentField.cached(grid, WORLD.medium, src, progress=True)
    cfg = get_configuration("P2")
    state = cfg.initial_state(seed)
    sim = Simulation(grid, WORLD.medium, src, cfg.cylinders(state), incident=inc)
    sim.run(1)  # compile outside the timing
    rng = np.random.default_rng(seed)
    steps = grid.steps(WORLD.action_interval)
    duration = steps * grid.dt
    t = time.perf_counter()
    for _ in range(WORLD.episode_actions):
        a = rng.uniform(-WORLD.max_step, WORLD.max_step, state.shape)
        if not cfg.is_feasible(state + a):
            a = np.zeros_like(a)  # a stand-in for the environment's action projection
        sim.run(steps, velocities=(a / duration).reshape(-1, 2))
        state = state + a
    return time.perf_counter() - t, sim.step_index


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    args = ap.parse_args(argv)
    print(f"machine: {describe()}")
    bw = copy_bandwidth()
    bound = bw / BYTES_PER_CELL
    print(
        f"copy bandwidth: {bw / 1e9:.1f} GB/s  ->  bandwidth bound {bound / 1e6:.0f} M cell-updates/s "
        f"({BYTES_PER_CELL} B per cell-update)\n"
    )
    print(f"{'grid':>10} {'M cell-updates/s':>18} {'fraction of bound':>18}")
    for n in (256, 512, 1024, 2048):  # 2048^2 (~150 MB of state) no longer fits in the caches
        steps = {256: 400, 512: 400, 1024: 100, 2048: 30}[n] // (4 if args.quick else 1)
        rate = throughput(n, steps)
        print(f"{n:>5}^2     {rate / 1e6:>14.0f}     {rate / bound:>14.2f}")
    if not args.quick:
        wall, steps = episode()
        print(
            f"\nP2 episode, 0.2 s ({steps} steps, {WORLD.episode_actions} actions, moving cylinders, energies every "
            f"step): {wall:.2f} s wall (goal < 5 s)"
        )


if __name__ == "__main__":
    main()
