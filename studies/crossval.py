"""Cross-validation of the FDTD solver against the T-matrix solution.

For each layout: the steady-state scattered field over the fluid cells of Omega (relative L2 error
against the T-matrix, with its limit), the time-mean scattered energy over 0.10-0.20 s against
``(1/2) int |P_sc|^2 dA``, the free field against ``S (i/4) H0``, and the error against resolution
with its slope. Writes ``crossval.csv`` / ``.md`` (tidy: config, task, method, seed, metric, ...),
``convergence.csv``, ``fields.png`` (T-matrix, FDTD and error maps side by side) and ``fields.nc``
(the same maps, labelled: :mod:`studies.fields`).

    python -m studies crossval --quick --out results/crossval
"""

from __future__ import annotations

import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import special

import scatter
from control.scenarios import WORLD
from scatter._area_rule import fluid_energy  # the area rule: the independent reference
from scatter.curves import CShape, Ellipse, Kite, Star
from scatter.fdtd import GaussianSource, Grid, Simulation
from scatter.fdtd.incident import IncidentField

from ._study import Study, figure, markdown_table, module_main, presets, save_figure
from .report import save_table


def _layouts():
    return {
        "one penetrable": (WORLD.cylinders([[0.0, 0.0]], [1.0]), 0.01),
        "one rigid": (scatter.Cylinders([[0.0, 0.0]], [1.0], "rigid"), 0.03),
        "two penetrable": (WORLD.cylinders([[0.5, 1.2], [2.8, -1.9]], [1.0, 0.7]), 0.03),
        "four rigid": (
            scatter.Cylinders([[0.5, 1.2], [2.8, -1.9], [-3.0, -2.5], [4.0, 3.5]], [1.0, 0.7, 0.5, 0.8], "rigid"),
            0.03,
        ),
        "one soft": (scatter.Cylinders([[0.0, 0.0]], [1.0], "soft"), 0.02),
        # shaped scatterers (the shape T-matrix of scatter.boundary_integral), as in tests/test_fdtd_shapes.py
        "rigid ellipse": (scatter.Shapes(Ellipse(1.0, 0.5), [[0.2, 0.1]], 0.4, "rigid"), 0.03),
        "soft ellipse": (scatter.Shapes(Ellipse(1.0, 0.5), [[0.2, 0.1]], 0.4, "soft"), 0.02),
        "penetrable star": (
            scatter.Shapes(
                Star(0.9, 0.25, 5),
                [[0.2, 0.1]],
                0.3,
                sound_speed=WORLD.cylinder_sound_speed,
                density=WORLD.cylinder_density,
            ),
            0.01,
        ),
        "penetrable C-shape": (
            scatter.Shapes(
                CShape(0.9, 0.3),
                [[0.2, 0.1]],
                0.0,
                sound_speed=WORLD.cylinder_sound_speed,
                density=WORLD.cylinder_density,
            ),
            0.02,
        ),
        # the ring ends in a 2-cell radius of curvature around a resonant cavity: the shape the
        # cut cells resolve worst (tests/test_fdtd_shapes.py follows its convergence)
        "rigid C-shape": (scatter.Shapes(CShape(0.9, 0.3), [[0.2, 0.1]], 0.0, "rigid"), 0.03),
        "rigid ellipse and soft kite": (
            scatter.Shapes([Ellipse(1.0, 0.5), Kite(0.6)], [[0.2, 1.2], [1.0, -1.6]], [0.4, 1.0], ["rigid", "soft"]),
            0.03,
        ),
    }


# layouts, domain half width, source, resolutions of the convergence study, its domain
PRESETS = presets(
    dict(
        cases=list(_layouts()), half_width=15.0, source=WORLD.source_position, ppw=20.0,
        convergence=[10.0, 14.0, 20.0, 28.0], convergence_half_width=6.0, energy=True,
    ),
    smoke=dict(
        cases=["one penetrable", "rigid ellipse"], half_width=6.0, source=(-3.0, 0.0), ppw=10.0, convergence=[8.0, 10.0],
        convergence_half_width=5.0, energy=False,
    ),
    full=dict(convergence=[10.0, 14.0, 20.0, 28.0, 40.0], convergence_half_width=15.0),
)  # fmt: skip


def _line_source(position):
    return scatter.LineSource(np.array(position, dtype=float), amplitude=WORLD.line_strength)


def _incident(ppw, half_width, position):
    grid = Grid.for_domain(half_width, WORLD.frequency, WORLD.medium.sound_speed, points_per_wavelength=ppw)
    src = GaussianSource(tuple(position), WORLD.source_width, WORLD.source_amplitude, WORLD.frequency)
    return grid, src, IncidentField.cached(grid, WORLD.medium, src, progress=True)


def _field_error(fd, tm, layout):
    """Relative L2 error over the cells wholly in the fluid and outside every circumscribed circle
    (where the T-matrix expansions converge: for circles, every fluid cell), and the reference map."""
    xx, yy = np.meshgrid(fd.x, fd.x)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    dist = np.linalg.norm(pts[:, None, :] - layout.centers[None], axis=-1)
    fluid = (fd.fluid_fraction.ravel() >= 1.0) & (dist > layout.radii).all(axis=1)
    ref = np.full(pts.shape[0], np.nan, dtype=complex)
    ref[fluid] = tm.scattered(pts[fluid])
    err = np.linalg.norm(fd.scattered_field.ravel()[fluid] - ref[fluid]) / np.linalg.norm(ref[fluid])
    return float(err), ref.reshape(fd.scattered_field.shape)


def _fdtd(cyl, src, ppw, half_width, incident):
    options = dict(points_per_wavelength=ppw, half_width=half_width, incident=incident)
    return scatter.solve(cyl, src, WORLD.frequency, WORLD.medium, method="fdtd", **options)


def _run(run) -> pd.DataFrame:
    args, cfg, out = run.args, run.cfg, run.out
    layouts = _layouts()
    rows = []
    maps = {}
    grid, gsrc, inc = _incident(cfg["ppw"], cfg["half_width"], cfg["source"])
    src = _line_source(cfg["source"])

    def row(config, metric, quantity, limit, task="crossval", ppw=grid.points_per_wavelength, **extra):
        tidy = dict(config=config, task=task, method="fdtd", seed=args.seed, metric=metric, quantity=quantity)
        rows.append(dict(tidy, limit=limit, ppw=ppw, **extra))

    x = grid.omega_centers
    xx, yy = np.meshgrid(x, x)
    r = np.hypot(xx - cfg["source"][0], yy - cfg["source"][1])
    free = WORLD.line_strength * 0.25j * special.hankel1(0, WORLD.wavenumber * r)
    ann = (r > 2.0) & (r < 0.8 * cfg["half_width"] + abs(cfg["source"][0]) / 2)
    free_err = float(np.linalg.norm((inc.amplitude - free)[ann]) / np.linalg.norm(free[ann]))
    row("free field", free_err, "incident field rel. L2 (annulus)", 0.005)

    for name in cfg["cases"]:
        cyl, limit = layouts[name]
        t0 = time.perf_counter()
        fd = _fdtd(cyl, src, cfg["ppw"], cfg["half_width"], inc)
        wall = time.perf_counter() - t0
        tm = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium)
        err, ref = _field_error(fd, tm, cyl)
        maps[name] = (fd, ref, cyl)
        row(name, err, "scattered field rel. L2", limit, wall_s=wall, steps=fd.steps)
        print(f"{name}: scattered-field error {err:.4f} (limit {limit}) in {wall:.1f} s")

    if cfg["energy"]:
        cyl, _ = layouts["two penetrable"]
        sim = Simulation(grid, WORLD.medium, gsrc, cyl, incident=inc)
        e = sim.run(grid.steps(WORLD.steady_window[1]))
        window = (e.times >= WORLD.steady_window[0]) & (e.times <= WORLD.steady_window[1])
        tm = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium)
        ref = fluid_energy(tm, cfg["half_width"], WORLD.wavelength / 30)
        mean = float(e.scattered[window].mean())
        row("two penetrable", abs(mean / ref - 1), "E_sc time mean vs (1/2) int |P_sc|^2", 0.02, fdtd=mean, tmatrix=ref)
        print(f"E_sc mean over {WORLD.steady_window} s: FDTD {mean:.4f}, T-matrix {ref:.4f}")

    conv = []
    cyl = WORLD.cylinders([[0.3, 0.2]], [1.0])
    position = (-0.6 * cfg["convergence_half_width"], 0.0)
    csrc = _line_source(position)
    tm = scatter.solve(cyl, csrc, WORLD.frequency, WORLD.medium)
    for ppw in cfg["convergence"]:
        g2, _, inc2 = _incident(ppw, cfg["convergence_half_width"], position)
        fd = _fdtd(cyl, csrc, ppw, cfg["convergence_half_width"], inc2)
        conv.append(dict(ppw=g2.points_per_wavelength, dx_m=g2.dx, error=_field_error(fd, tm, cyl)[0]))
    conv = pd.DataFrame(conv)
    slope = float(-np.polyfit(np.log(conv.ppw), np.log(conv.error), 1)[0]) if len(conv) > 1 else float("nan")
    row("one penetrable", slope, "error slope vs points per wavelength", None, task="convergence", ppw=None)

    table = pd.DataFrame(rows)
    print(save_table(table, out, "crossval"))
    print(save_table(conv, out, "convergence"))
    _figure(maps, conv, slope, out / "fields.png")
    _write_fields(maps, cfg["source"], out / "fields.nc")
    run.write_results(
        ppw=float(grid.points_per_wavelength),
        dx=float(grid.dx),
        half_width=cfg["half_width"],
        source=list(cfg["source"]),
    )
    print(f"\nwrote {out / 'fields.png'}")
    return table


def _write_fields(maps, source, path) -> None:
    """The T-matrix and FDTD scattered fields of every case (one grid), labelled (:mod:`studies.fields`)."""
    from .fields import field_dataset, write_fields

    names = list(maps)
    fd0 = maps[names[0]][0]
    tmatrix = np.stack([maps[n][1] for n in names])
    fdtd = np.stack([np.where(np.isnan(maps[n][1]), np.nan, maps[n][0].scattered_field) for n in names])
    ds = field_dataset(
        fd0.x,
        fd0.x,
        {"p_sc_tmatrix": tmatrix, "p_sc_fdtd": fdtd},
        [maps[n][2] for n in names],
        world=WORLD,
        case=names,
        description="scattered pressure of each case by the T-matrix and by the FDTD (steady amplitude) at the FDTD's "
        "cell centres, NaN outside the fluid; line source at (source_x_m, source_y_m)",
        source_x_m=float(source[0]),
        source_y_m=float(source[1]),
    )
    write_fields(ds, path)


def render(page) -> str:
    """The results page of a cross-validation folder, from its CSVs and ``results.json``."""
    meta, t, conv = page.meta, page.csv("crossval.csv"), page.csv("convergence.csv")
    slope = t[t.task == "convergence"].metric
    conv_text = ", ".join(f"{100 * r.error:.2g} % at {r.ppw:.0f}" for r in conv.itertuples())
    return page.markdown(
        "Cross-validation: FDTD against the T-matrix",
        page.provenance(
            f" FDTD grid: {meta['ppw']:.1f} points per wavelength (dx = {100 * meta['dx']:.2f} cm), "
            f"Omega = [-{meta['half_width']:g}, {meta['half_width']:g}]^2 m, source at ({meta['source'][0]:g}, "
            f"{meta['source'][1]:g}) m; relative L2 errors of the scattered field over the fluid cells of Omega; "
            "computed from `crossval.csv` and `convergence.csv` by `studies.crossval.render`."
        ),
        markdown_table(
            "case | quantity | FDTD vs T-matrix | limit | within",
            (
                f"{r.config} | {r.quantity} | {100 * r.metric:.3g} % | {100 * r.limit:g} % | "
                f"{'yes' if r.metric <= r.limit else '**no**'}"
                for r in t[t.task == "crossval"].itertuples()
            ),
        ),
        f"Convergence (one penetrable cylinder, reduced domain): {conv_text} points per wavelength"
        + (f", slope {float(slope.iloc[0]):.2f}." if len(slope) else "."),
        figure("fields.png"),
        figure("convergence.png"),
    )


def _figure(maps, conv, slope, path):
    names = list(maps)
    fig, axes = plt.subplots(len(names), 3, figsize=(13, 4 * len(names)), squeeze=False, constrained_layout=True)
    for row, name in zip(axes, names):
        fd, ref, cyl = maps[name]
        ext = [fd.x[0], fd.x[-1], fd.x[0], fd.x[-1]]
        vmax = np.nanmax(np.abs(ref))
        for ax, data, title in (
            (row[0], ref.real, f"{name}: T-matrix Re P_sc"),
            (row[1], np.where(np.isnan(ref), np.nan, fd.scattered_field.real), "FDTD Re P_sc"),
            (row[2], np.abs(fd.scattered_field - ref) / vmax, "|FDTD - T-matrix| / max|P_sc|"),
        ):
            im = ax.imshow(
                data,
                origin="lower",
                extent=ext,
                cmap="RdBu_r" if "Re" in title else "magma",
                vmin=-vmax if "Re" in title else 0,
                vmax=vmax if "Re" in title else None,
            )
            ax.set_title(title)
            if isinstance(cyl, scatter.Shapes):
                for poly in cyl.polygons():
                    ax.plot(*poly.exterior.xy, color="k", lw=0.8)
            else:
                for c, a in zip(cyl.centers, cyl.radii):
                    ax.add_patch(plt.Circle(c, a, fill=False, color="k", lw=0.8))
            fig.colorbar(im, ax=ax, shrink=0.8)
    save_figure(fig, path, dpi=75)  # one row per case: 11 rows at 75 dpi keep the file near 2 MB
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.loglog(conv.ppw, conv.error, "o-")
    ax.set_xlabel("points per wavelength")
    ax.set_ylabel("scattered-field relative L2 error")
    ax.set_title(f"FDTD vs T-matrix, slope {slope:.2f}")
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, path.with_name("convergence.png"), dpi=100, bbox_inches="tight")


STUDY = Study(
    "crossval", __doc__, PRESETS, _run, render, ("crossval.csv", "convergence.csv", "fields.png", "convergence.png")
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
