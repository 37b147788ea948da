"""A small scatter demonstration: the scenario's P4 layout lit by the 1 kHz source.

Prints a table of what the T-matrix solution says about each cylinder (truncation order, the
gradient of the scattered energy over the fluid part of Omega with respect to its centre and
radius, moving-boundary terms included) and
writes a figure of the total and scattered pressure with the steepest-descent directions for
suppression drawn on the cylinders, the same maps as labelled arrays (``fields.nc``,
:mod:`studies.fields`), and the results page.

    python -m studies demo --out results/demo [--smoke] [--seed 0]
"""

from __future__ import annotations

import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import scatter
from control.scenarios import WORLD, get_configuration

from ._study import Study, figure, markdown_table, module_main, presets, save_figure
from .fields import field_dataset, write_fields
from .report import save_table

PRESETS = presets(dict(pixels=240), smoke=dict(pixels=60), full=dict(pixels=400))  # the field maps' grid


def _configure(cfg: dict, args) -> None:
    cfg.update(configuration="P4", state=get_configuration("P4").initial_state(args.seed).tolist())


def _run(run) -> pd.DataFrame:
    args, out, pixels = run.args, run.out, run.cfg["pixels"]
    cfg = get_configuration(run.cfg["configuration"])
    cyl = cfg.cylinders(np.array(run.cfg["state"]))
    src = WORLD.line_source()

    t0 = time.perf_counter()
    sol = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium)
    t_solve = time.perf_counter() - t0
    t0 = time.perf_counter()
    # (1/2) int_fluid |P_sc|^2 dA over Omega and its exact layout derivative, the moving fluid
    # boundary included (boundary integrals, scatter.region_energy)
    energy, d_centers, d_radii = scatter.region_energy(sol, WORLD.omega_region, gradient=True)
    t_grad = time.perf_counter() - t0
    e_focus = scatter.region_energy(sol, WORLD.focus_region)

    rows = [
        dict(
            cylinder=j,
            x_m=c[0],
            y_m=c[1],
            radius_m=a,
            order=int(n),
            dE_dx=d_centers[j, 0],
            dE_dy=d_centers[j, 1],
            dE_dr=d_radii[j],
        )
        for j, (c, a, n) in enumerate(zip(cyl.centers, cyl.radii, sol.orders))
    ]
    table = pd.DataFrame(rows)
    summary = pd.DataFrame(
        [
            dict(quantity="E_sc = (1/2) int_fluid |P_sc|^2 dA", value=energy, unit="Pa^2 m^2"),
            dict(quantity="E_focus (quadrant x>0, y>0)", value=e_focus, unit="Pa^2 m^2"),
            dict(quantity="TSCS", value=sol.tscs(), unit="m"),
            dict(quantity="solve time", value=t_solve, unit="s"),
            dict(quantity="energy + gradient time", value=t_grad, unit="s"),
        ]
    )
    print(f"P4 layout of seed {args.seed}, line source at {WORLD.source_position} m, f = {WORLD.frequency:g} Hz\n")
    print(save_table(table, out, "cylinders"))
    print()
    print(save_table(summary, out, "summary"))

    x = np.linspace(-WORLD.half_width, WORLD.half_width, pixels)
    grid = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)
    total = sol.total(grid).reshape(pixels, pixels)
    inside = cyl.containing(grid) >= 0
    sc = np.full(len(grid), np.nan, dtype=complex)
    sc[~inside] = sol.scattered(grid[~inside])
    sc = sc.reshape(pixels, pixels)

    fig, axes = plt.subplots(1, 2, figsize=(11, 5), constrained_layout=True)
    ext = [x[0], x[-1], x[0], x[-1]]
    im0 = axes[0].imshow(total.real, origin="lower", extent=ext, cmap="RdBu_r", vmin=-2, vmax=2)
    axes[0].set_title("Re P_total (Pa)")
    fig.colorbar(im0, ax=axes[0], shrink=0.8)
    im1 = axes[1].imshow(np.abs(sc), origin="lower", extent=ext, cmap="magma")
    axes[1].set_title("|P_sc| (Pa), arrows: -dE_sc/dc")
    fig.colorbar(im1, ax=axes[1], shrink=0.8)
    for ax in axes:
        for c, a in zip(cyl.centers, cyl.radii):
            ax.add_patch(plt.Circle(c, a, fill=False, color="k", lw=1.2))
        ax.plot(*WORLD.source_position, "k*", ms=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    descent = -d_centers / np.max(np.linalg.norm(d_centers, axis=1))
    axes[1].quiver(
        cyl.centers[:, 0],
        cyl.centers[:, 1],
        descent[:, 0],
        descent[:, 1],
        color="cyan",
        angles="xy",
        scale_units="xy",
        scale=0.5,
    )
    save_figure(fig, out / "fields.png", dpi=110)
    ds = field_dataset(
        x,
        x,
        {"p_total": total, "p_sc": sc},
        cyl,
        world=WORLD,
        description=f"T-matrix pressure of configuration {cfg.name}, layout of seed {args.seed} (test stream), line "
        "source; p_sc is NaN inside the cylinders",
        configuration=cfg.name,
    )
    write_fields(ds, out / "fields.nc")
    run.write_results(seed=args.seed, pixels=pixels)
    print(f"\nwrote {out / 'fields.png'}, {out / 'fields.nc'}, {out / 'cylinders.csv'}, {out / 'summary.csv'}")
    return table


def render(page) -> str:
    """The results page of a demo folder, from ``cylinders.csv``, ``summary.csv`` and ``results.json``."""
    meta = page.meta
    return page.markdown(
        "A P4 layout lit by the 1 kHz line source",
        page.provenance(
            f" Layout of seed {meta['seed']} of the test stream; fields on a {meta['pixels']} x {meta['pixels']} grid "
            "(`fields.nc`: x, y in m, complex pressure in Pa as real and imaginary parts)."
        ),
        markdown_table(
            "quantity | value | unit",
            (f"{r.quantity} | {r.value:.6g} | {r.unit}" for r in page.csv("summary.csv").itertuples()),
        ),
        markdown_table(
            "cylinder | x (m) | y (m) | radius (m) | order | dE/dx | dE/dy | dE/dr",
            (
                f"{r.cylinder} | {r.x_m:.4g} | {r.y_m:.4g} | {r.radius_m:.4g} | {r.order} | {r.dE_dx:.4g} | "
                f"{r.dE_dy:.4g} | {r.dE_dr:.4g}"
                for r in page.csv("cylinders.csv").itertuples()
            ),
        ),
        figure("fields.png"),
    )


FILES = ("cylinders.csv", "summary.csv", "fields.png", "fields.nc")  # the page is rendered from, and shows
STUDY = Study("demo", __doc__, PRESETS, _run, render, FILES, configure=_configure)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
