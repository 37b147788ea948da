"""Shapes moving in the FDTD: the cost of a rebuild, and how close sub-stepped jumps come to motion
every step.

Run: ``python benchmarks/bench_shape_motion.py [--repeat N] [--out FILE]``. On the reduced domain of
the tests (Omega = [-6, 6]^2 m, line source at (-4, 0), 20 points per wavelength, 1 kHz):

- **Rebuild**: the coefficients of a rigid ellipse and a soft kite (tests/test_fdtd_shapes.py's
  jump) after a move, with the library's signed distances and tile clips
  (:class:`scatter.fdtd.shape_cells._Boundary`) against shapely's on the whole 2048-gon (what
  ``fill_shapes`` did before: ``shapely.distance`` to every edge, intersections with the whole
  polygon), interleaved in this run; both give the same coefficients bit for bit (checked here).
  Beside them, one leapfrog step of that simulation.
- **Motion**: a disc of radius 0.8 m moving 10 ms at 60 m/s (9.4 cells) after 8 ms still, then 2 ms
  still; the fluid's pressure at the end and E_sc throughout compared with the same disc moving
  every step (``scatter.Cylinders``, the reference of the circles):
  - penetrable: the disc as a curve (``Ellipse(0.8, 0.8)``) by sub-stepped jumps of at most
    ``SHAPE_JUMP`` cells;
  - rigid: the disc itself jumping (``move_to``) at the same cadence, at 6, 20 and 60 m/s: the
    rigid rules' own dependence on how often they run (a shape takes exactly these jumps, to
    3.6e-4: tests/test_fdtd_shapes.py).
  The wall time of each moving run is beside it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import best_time, describe, report, revision  # noqa: E402

import scatter  # noqa: E402
import scatter.fdtd.simulation as simulation_module  # noqa: E402
from control.scenarios import WORLD  # noqa: E402
from scatter.curves import Ellipse, Kite  # noqa: E402
from scatter.fdtd import GaussianSource, Grid, Simulation, shape_cells  # noqa: E402
from scatter.fdtd.incident import IncidentField  # noqa: E402

PEN = dict(sound_speed=1032.0, density=1000.0)
HALF_WIDTH, POSITION = 6.0, (-4.0, 0.0)


class _ShapelyBoundary:
    """The previous primitives: shapely's distance to every edge, intersections with the whole polygon."""

    def __init__(self, poly, dx):
        self.poly = poly

    def signed_distance(self, x, y, band):
        import shapely

        d = shapely.distance(self.poly.exterior, shapely.points(np.ravel(x), np.ravel(y))).reshape(np.shape(x))
        return np.clip(np.where(shapely.contains_xy(self.poly, x, y), -d, d), -band, band)

    def intersection(self, geoms, x, y, ring=False):
        import shapely

        return shapely.intersection(geoms, self.poly.exterior if ring else self.poly)


def _setup():
    grid = Grid.for_domain(HALF_WIDTH, WORLD.frequency, WORLD.medium.sound_speed, points_per_wavelength=20.0)
    src = GaussianSource(POSITION, WORLD.source_width, WORLD.source_amplitude, WORLD.frequency)
    return grid, src, IncidentField.cached(grid, WORLD.medium, src, progress=True)


def rebuild(grid, src, inc, repeat):
    """Seconds per move_to with each primitive, one step, and whether the coefficients agree."""
    before = scatter.Shapes([Ellipse(1.0, 0.5), Kite(0.6)], [[0.2, 1.2], [1.0, -1.6]], [0.4, 1.0], ["rigid", "soft"])
    after = before.moved([[0.35, 1.1], [1.0, -1.75]], [0.5, 1.2])
    sim = Simulation(grid, WORLD.medium, src, before, incident=inc)
    sim.run(20)
    out, mats = {}, {}
    library = shape_cells._Boundary
    for name, cls in (("library", library), ("shapely", _ShapelyBoundary)) * repeat:
        shape_cells._Boundary = cls
        try:
            t = time.perf_counter()
            sim.move_to(after.centers, angles=after.angles)
            out[name] = min(out.get(name, np.inf), time.perf_counter() - t)
            mats[name] = [m.copy() for m in sim._mats]
            sim.move_to(before.centers, angles=before.angles)
        finally:
            shape_cells._Boundary = library
    same = all(np.array_equal(a, b) for a, b in zip(mats["library"], mats["shapely"]))
    out["step"] = best_time(lambda: sim.run(1), 50)
    return out, same


def _fluid_pressure(sim):
    o = sim.grid.omega
    return np.where(sim._mats[3][o, o] >= 1.0, sim.pressure(), 0.0)


def _moving(grid, src, inc, layout, speed, jump=None, disc_jumps=None):
    """(E_sc of the last 12 ms, fluid pressure at the end, wall s of the 10 ms moving run)."""
    sim = Simulation(grid, WORLD.medium, src, layout, incident=inc)
    sim.run(grid.steps(8e-3))
    steps, u = grid.steps(10e-3), np.array([[speed, 0.0]])
    t = time.perf_counter()
    if disc_jumps is not None:
        # the sub-runs of Simulation.run for shapes at this jump
        bounds, records = simulation_module.sub_runs(steps, speed * steps * grid.dt / grid.dx, disc_jumps), []
        for k in range(len(bounds) - 1):
            sim.move_to(layout.centers + u * 0.5 * (bounds[k] + bounds[k + 1]) * grid.dt)
            records.append(sim.run(int(bounds[k + 1] - bounds[k])))
        sim.move_to(layout.centers + u * steps * grid.dt)
    else:
        saved = simulation_module.SHAPE_JUMP
        simulation_module.SHAPE_JUMP = saved if jump is None else jump
        try:
            records = [sim.run(steps, velocities=u)]
        finally:
            simulation_module.SHAPE_JUMP = saved
    wall = time.perf_counter() - t
    records.append(sim.run(grid.steps(2e-3)))
    return np.concatenate([r.scattered for r in records]), _fluid_pressure(sim), wall


def _compare(ref, run):
    e = np.max(np.abs(run[0] - ref[0])) / np.max(ref[0])
    p = np.linalg.norm(run[1] - ref[1]) / np.linalg.norm(ref[1])
    return f"pressure {p:7.2%}   E_sc (max) {e:7.2%}   {run[2]:6.2f} s"


def motion(grid, src, inc):
    c0 = [[0.5, 0.3]]
    lines = ["penetrable disc r = 0.8 m, 60 m/s for 10 ms, against the Cylinder moving every step:"]
    ref = _moving(grid, src, inc, scatter.Cylinders(c0, [0.8], "penetrable", **PEN), 60.0)
    lines.append(f"  every step (Cylinders)                          {ref[2]:6.2f} s")
    curve = scatter.Shapes(Ellipse(0.8, 0.8), c0, 0.0, **PEN)
    for jump in (1.0, 0.5, 0.25, 0.125):
        tag = " (default)" if jump == simulation_module.SHAPE_JUMP else ""
        run = _moving(grid, src, inc, curve, 60.0, jump)
        lines.append(f"  as a curve, jumps <= {jump:5.3f} cells{tag:10s}  " + _compare(ref, run))
    disc = scatter.Cylinders(c0, [0.8], "rigid")
    for speed in (6.0, 20.0, 60.0):
        lines.append(f"rigid disc r = 0.8 m, {speed:g} m/s: the disc jumping (move_to) against it moving every step:")
        ref = _moving(grid, src, inc, disc, speed)
        lines.append(f"  every step                                      {ref[2]:6.2f} s")
        for jump in (0.5, 0.25, 0.125):
            run = _moving(grid, src, inc, disc, speed, disc_jumps=jump)
            lines.append(f"  jumps of {jump:5.3f} cells                          " + _compare(ref, run))
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None, help="also write the report to this file")
    args = ap.parse_args(argv)
    grid, src, inc = _setup()
    times, same = rebuild(grid, src, inc, args.repeat)
    lines = [
        f"machine: {describe()}",
        f"commit: {revision()}",
        f"reduced domain: Omega = [-{HALF_WIDTH:g}, {HALF_WIDTH:g}]^2 m, {grid.n} cells across (dx = {grid.dx:.4f} m, "
        f"dt = {grid.dt:.3g} s), source at {POSITION}",
        "",
        f"rebuild after a jump (rigid ellipse + soft kite; best of {args.repeat}, interleaved):",
        f"  k-d tree distances, tile clips:  {times['library'] * 1e3:7.1f} ms",
        f"  shapely on the whole 2048-gon:   {times['shapely'] * 1e3:7.1f} ms   "
        f"({times['shapely'] / times['library']:.1f}x; coefficients bit for bit equal: {same})",
        f"  one leapfrog step:               {times['step'] * 1e3:7.2f} ms   (a rebuild costs "
        f"{times['library'] / times['step']:.0f} steps)",
        "",
    ]
    lines += motion(grid, src, inc)
    report(lines, args.out)


if __name__ == "__main__":
    main()
