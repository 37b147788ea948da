"""Shapes: the boundary-integral T-matrix of each built-in curve against ka, and a 100-shape lattice
against 100 circles of the same orders.

Run: ``python benchmarks/bench_shapes.py [--repeat N] [--out FILE]``. Every figure is the best of N
repeats measured in this run, each T-matrix computed afresh (caches cleared: the time a designer
waits the first time a shape, kind and frequency is asked for; later calls are cache hits); the
ratio is between figures of this run only. The library's defaults throughout (tolerance 1e-10).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import describe, report, revision  # noqa: E402

import scatter  # noqa: E402
from scatter import boundary_integral as bi  # noqa: E402
from scatter.curves import CShape, Ellipse, Kite, Star, Superellipse  # noqa: E402

MEDIUM = scatter.Medium(1531.0, 1000.0)
FREQ = 1000.0
K = MEDIUM.wavenumber(FREQ)


#: The built-in curves of the T-matrix table, each of unit circumradius (about).
SHAPES = {
    "ellipse 2:1": Ellipse(1.0, 0.5),
    "superellipse p=4": Superellipse(1.0, 0.7, 4),
    "star n=5 e=0.2": Star(1.0 / 1.2, 0.2, 5),
    "kite": Kite(0.6),
    "C-shape": CShape(0.87, 0.26),
}


def cases():
    """``(name, curve, ka, kind, k, interior)`` of the T-matrix table: each curve of :data:`SHAPES` at
    ka = 2, 5, 10, rigid and penetrable (interior sound speed 1032 m/s, equal densities)."""
    for name, curve in SHAPES.items():
        for ka in (2.0, 5.0, 10.0):
            k = ka / curve.reach
            for kind in ("rigid", "penetrable"):
                interior = (k * MEDIUM.sound_speed / 1032.0, 1000.0, 1000.0) if kind == "penetrable" else None
                yield name, curve, ka, kind, k, interior


def clear_caches(module=bi):
    """Empty the T-matrix caches of ``module`` (``scatter.boundary_integral`` or an older copy of it)."""
    module._cached.cache_clear()
    module._HIGHEST.clear()


def best(fun, repeat, clear=True):
    """Fastest of ``repeat`` calls (caches cleared before each when ``clear``) and its result."""
    runs = []
    for _ in range(repeat):
        if clear:
            clear_caches()
        t = time.perf_counter()
        out = fun()
        runs.append((time.perf_counter() - t, out))
    return min(runs, key=lambda r: r[0])


def t_matrix_table(repeat: int) -> pd.DataFrame:
    """Seconds per T-matrix (order and nodes automatic) for unit-reach shapes at ka = 2, 5, 10."""
    rows = []
    for name, curve, ka, kind, k, interior in cases():
        secs, tm = best(lambda: bi.shape_t_matrix(curve, kind, k, interior=interior), repeat)
        rows.append(dict(shape=name, kind=kind, ka=ka, order=tm.order, nodes=tm.nodes, seconds=secs))
    return pd.DataFrame(rows)


def lattice_comparison(repeat: int) -> dict:
    """A 10 x 10 lattice of rotated ellipses (semi-axes 0.3 x 0.15 m, spacing 1 m) against 100 circles
    of radius 0.3 m (the ellipses' circumradius) at the same orders (the shapes' automatic ones),
    ``method="auto"`` for both (GMRES above 1,500 unknowns), plane wave."""
    x = np.arange(10) * 1.0
    centers = np.stack(np.meshgrid(x, x), -1).reshape(-1, 2)
    angles = np.random.default_rng(0).uniform(0, np.pi, len(centers))
    shapes = scatter.Shapes(Ellipse(0.3, 0.15), centers, angles, "rigid")
    circles = scatter.Cylinders(centers, 0.3, "rigid")
    src = scatter.PlaneWave()
    orders = scatter.solve(shapes, src, FREQ, MEDIUM).orders  # the shapes' own automatic orders
    t_shapes, _ = best(lambda: scatter.solve(shapes, src, FREQ, MEDIUM, order=orders).tscs(), repeat, clear=False)
    t_first, _ = best(lambda: scatter.solve(shapes, src, FREQ, MEDIUM, order=orders).tscs(), 1, clear=True)
    t_circles, _ = best(lambda: scatter.solve(circles, src, FREQ, MEDIUM, order=orders).tscs(), repeat, clear=False)
    methods = {scatter.solve(x, src, FREQ, MEDIUM, order=orders).method for x in (shapes, circles)}
    return dict(
        methods="/".join(sorted(methods)),
        orders=f"{orders.min()}-{orders.max()}",
        unknowns=int(np.sum(2 * orders + 1)),
        shapes=t_shapes,
        shapes_first=t_first,
        circles=t_circles,
        ratio=t_shapes / t_circles,
    )


def gmres_iterations() -> dict:
    """GMRES iterations (solve and adjoint) on a 6 x 6 lattice of mixed rotated shapes (ellipses, stars,
    C-shapes, circles; spacing 2.2 m, a line source) with the default preconditioner, and the dense
    LU's time beside it."""
    from scatter.curves import CircleCurve

    g = np.arange(6) * 2.2
    centers = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    curves = [Ellipse(0.8, 0.35), Star(0.6, 0.2, 5), CShape(0.7, 0.2), CircleCurve(0.5)]
    angles = np.random.default_rng(0).uniform(0, 2 * np.pi, len(centers))
    shapes = scatter.Shapes([curves[i % 4] for i in range(len(centers))], centers, angles, "rigid")
    src = scatter.LineSource([-10.0, 0.3])
    orders = scatter.solve(shapes, src, FREQ, MEDIUM).orders
    t, sol = best(lambda: scatter.solve(shapes, src, FREQ, MEDIUM, order=orders, method="iterative"), 1, clear=False)
    scatter.tscs_gradient(sol)
    t_lu, _ = best(lambda: scatter.solve(shapes, src, FREQ, MEDIUM, order=orders, method="tmatrix"), 1, clear=False)
    return dict(unknowns=int(np.sum(2 * orders + 1)), iterations=sol.iterations, gmres=t, dense=t_lu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None, help="also write the report to this file")
    args = ap.parse_args(argv)
    lines = [
        f"machine: {describe()}",
        f"commit: {revision()}",
        f"k = {K:.4f} rad/m (1 kHz in water); defaults (tol 1e-10)",
        "",
    ]
    table = t_matrix_table(args.repeat)
    lines.append("T-matrix of one shape (caches cleared; order and nodes automatic), seconds:")
    lines.append(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    worst = table[table.ka <= 10].groupby("kind").seconds.max()
    lines.append(f"slowest at ka <= 10: {worst.to_dict()}  (goal < 0.1 s)")
    lat = lattice_comparison(args.repeat)
    lines += [
        "",
        f"10 x 10 lattice, rotated ellipses 0.3 x 0.15 m vs circles r = 0.3 m, orders {lat['orders']} "
        f"({lat['unknowns']} unknowns), method auto ({lat['methods']}), solve + TSCS:",
        f"  shapes (T-matrices cached):   {lat['shapes']:.3f} s",
        f"  shapes (first call, computed): {lat['shapes_first']:.3f} s",
        f"  circles, same orders:          {lat['circles']:.3f} s",
        f"  ratio shapes / circles:        {lat['ratio']:.2f}   (goal ~1)",
    ]
    it = gmres_iterations()
    lines += [
        "",
        f"6 x 6 lattice of mixed rotated shapes ({it['unknowns']} unknowns), GMRES with the default preconditioner:",
        f"  iterations {it['iterations']} (solve, then the TSCS gradient's adjoint); {it['gmres']:.3f} s against "
        f"{it['dense']:.3f} s for the dense LU",
    ]
    report(lines, args.out)


if __name__ == "__main__":
    main()
