"""A designer's example: the radii of a 10 x 10 lattice of rigid cylinders optimized to focus a plane
wave at a point behind it (a graded-index sonic-crystal lens, designed on exact gradients).

The centres stay on a square lattice (constant ``a``); each radius may vary in ``[r_min, r_max]``
with ``2 r_max + min_gap < a``, so no two cylinders can touch and the bounds are the only
constraints (L-BFGS-B, :func:`scatter.design.optimize_design`). The objective is the intensity
``|P|^2`` of the total pressure at the focal point under a unit plane wave along +x (at one
frequency, or the mean over a band in the full preset), relative to the free field's ``|P_inc|^2 = 1``.
The reference is the best **uniform** lattice (every radius equal, scanned over the bounds): what a
designer gets without optimization. Writes ``radii.csv`` (the layout before and after),
``history.csv``, ``uniform.csv``, ``band.csv`` (the focal intensity against frequency for the start,
the best uniform lattice and the design), ``summary.csv``, ``fields.png`` and ``band.png``. A killed
run resumes from ``checkpoint.npz`` (the last iterate) with ``--resume``.

    python -m studies lens --quick --out results/lens
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import scatter
from control.scenarios import WORLD
from scatter.design import FreeDesign, Objective, PointIntensity, optimize_design
from scatter.spectrum import sweep

from ._study import Study, figure, markdown_table, module_main, presets, save_figure
from .report import save_table

PRESETS = presets(
    dict(
        side=10, lattice=0.6, radius=0.15, r_min=0.05, r_max=0.25, min_gap=0.05, focus=(5.0, 0.0),
        frequencies=[1000.0], order_tol=1e-6, max_iter=60, uniform=21, band=(600.0, 1400.0, 41), map_points=(150, 100),
    ),
    smoke=dict(side=3, focus=(2.5, 0.0), order_tol=1e-4, max_iter=3, uniform=5, band=(800.0, 1200.0, 5), map_points=(30, 20)),
    full=dict(
        frequencies=[900.0, 950.0, 1000.0, 1050.0, 1100.0], order_tol=1e-8, max_iter=200, uniform=41,
        band=(600.0, 1400.0, 81), map_points=(220, 150),
    ),
)  # fmt: skip


def lattice(side: int, spacing: float, radius: float) -> scatter.Cylinders:
    """``side`` x ``side`` rigid cylinders of one radius on a square lattice centred at the origin."""
    xs = (np.arange(side) - (side - 1) / 2) * spacing
    centers = np.array([(x, y) for x in xs for y in xs])
    return scatter.Cylinders(centers, np.full(len(centers), radius), kind="rigid")


def lens_problem(cfg: dict, workers: int = 1):
    """The design (radii free within bounds) and its objective (focal intensity over the frequencies,
    ``workers`` of them solved at a time)."""
    if 2 * cfg["r_max"] + cfg["min_gap"] >= cfg["lattice"]:
        raise ValueError(
            f"r_max = {cfg['r_max']} m lets neighbours on a {cfg['lattice']} m lattice come within "
            f"{cfg['lattice'] - 2 * cfg['r_max']:.3g} m < min_gap = {cfg['min_gap']} m: lower r_max"
        )
    cyl = lattice(cfg["side"], cfg["lattice"], cfg["radius"])
    design = FreeDesign(
        cyl, move=False, resize=True, radius_bounds=(cfg["r_min"], cfg["r_max"]), min_gap=cfg["min_gap"]
    )
    return design, focus_objective(cfg, workers)


def focus_objective(cfg: dict, workers: int = 1) -> Objective:
    """``|P|^2`` of the total pressure at ``cfg["focus"]`` under a unit plane wave along +x, the mean
    over ``cfg["frequencies"]`` (Hz), solved to the multipole accuracy ``cfg["order_tol"]``, ``workers``
    frequencies at a time (worker processes, where there are several frequencies)."""
    return Objective(
        PointIntensity([cfg["focus"]]),
        scatter.PlaneWave(0.0),
        WORLD.medium,
        cfg["frequencies"],
        options={"order_tol": cfg["order_tol"]},
        n_jobs=workers if len(cfg["frequencies"]) > 1 else 1,
    )


def _focal_intensity(solution, point) -> float:
    return float(np.abs(solution.total(np.asarray(point)[None])[0]) ** 2)


def focal_band(cylinders, cfg, n_jobs) -> tuple[np.ndarray, np.ndarray]:
    """The frequencies (F,) Hz of ``cfg["band"]`` ``(low, high, count)`` and the focal intensity (F,)
    of a layout (cylinders or shapes) at each, under the unit plane wave along +x."""
    import functools

    lo, hi, n = cfg["band"]
    f = np.linspace(lo, hi, int(n))
    measure = functools.partial(_focal_intensity, point=cfg["focus"])
    return f, np.array(
        sweep(cylinders, scatter.PlaneWave(0.0), f, WORLD.medium, measure, order_tol=cfg["order_tol"], n_jobs=n_jobs)
    )


def _run(run) -> pd.DataFrame:
    args, cfg, out = run.args, run.cfg, run.out
    design, objective = lens_problem(cfg, args.workers)
    start = design.x0

    if not (out / "radii.csv").exists():
        ckpt = out / "checkpoint.npz"
        history = []
        x0, done = start, 0
        if ckpt.exists():
            with np.load(ckpt) as saved:
                x0, done, history = saved["x"], int(saved["iteration"]), [tuple(r) for r in saved["history"]]
            print(f"resuming from iteration {done} of {cfg['max_iter']}")
        initial = objective(design.cylinders(start))[0]

        def checkpoint(iteration, x, value):
            history.append((done + iteration, value))
            tmp = ckpt.with_name("checkpoint.tmp.npz")
            np.savez(tmp, x=x, iteration=done + iteration, history=np.array(history))
            tmp.replace(ckpt)  # atomic: a kill mid-write leaves the previous checkpoint
            if iteration % 10 == 0:
                print(f"iteration {done + iteration}: focal intensity {value:.4g}", flush=True)

        res = optimize_design(
            design, objective, "maximize", x0=x0, method="L-BFGS-B", max_iter=max(1, cfg["max_iter"] - done),
            callback=checkpoint,
        )  # fmt: skip
        rows = [(0, initial)] + history
        hist = pd.DataFrame(rows, columns=["iteration", "focal_intensity"]).drop_duplicates("iteration", keep="last")
        hist.to_csv(out / "history.csv", index=False)
        c = design.base.centers
        radii = pd.DataFrame(
            dict(cylinder=np.arange(len(c)), x_m=c[:, 0], y_m=c[:, 1], initial_radius_m=start, radius_m=res.x)
        )
        save_table(radii, out, "radii")  # last: its presence marks the optimization done
        (out / "optimizer.json").write_text(
            json.dumps(dict(message=res.message, success=res.success, evaluations=res.evaluations), indent=2)
        )
    radii = pd.read_csv(out / "radii.csv")
    optimized = design.cylinders(radii.radius_m.to_numpy())

    if not (out / "uniform.csv").exists():
        from scipy.optimize import minimize_scalar

        def uniform_value(r):
            return objective(design.cylinders(np.full(design.size, r)))[0]

        scan = np.linspace(cfg["r_min"], cfg["r_max"], cfg["uniform"])
        values = [uniform_value(r) for r in scan]
        # the scan steps across sharp resonances: refine about its best point (bounded 1-D search)
        i = int(np.argmax(values))
        lo, hi = scan[max(i - 1, 0)], scan[min(i + 1, len(scan) - 1)]
        best = minimize_scalar(lambda r: -uniform_value(r), bounds=(lo, hi), method="bounded", options={"xatol": 1e-5})
        rows = pd.DataFrame(dict(radius_m=scan, focal_intensity=values, refined=False))
        rows = pd.concat([rows, pd.DataFrame(dict(radius_m=[best.x], focal_intensity=[-best.fun], refined=[True]))])
        save_table(rows.sort_values("radius_m"), out, "uniform")
    uniform = pd.read_csv(out / "uniform.csv")
    best_r = float(uniform.radius_m[uniform.focal_intensity.idxmax()])
    best_uniform = design.cylinders(np.full(design.size, best_r))

    if not (out / "band.csv").exists():
        f, start_band = focal_band(design.base, cfg, args.workers)
        _, uniform_band = focal_band(best_uniform, cfg, args.workers)
        _, design_band = focal_band(optimized, cfg, args.workers)
        band = pd.DataFrame(dict(frequency_hz=f, start=start_band, best_uniform=uniform_band, design=design_band))
        save_table(band, out, "band")
    hist = pd.read_csv(out / "history.csv")
    summary = pd.DataFrame(
        [
            ("focal intensity, start (uniform r = %g m)" % cfg["radius"], float(hist.focal_intensity.iloc[0])),
            ("focal intensity, best uniform lattice (r = %.4f m)" % best_r, float(uniform.focal_intensity.max())),
            ("focal intensity, design", float(objective(optimized)[0])),
            ("design / best uniform", float(objective(optimized)[0] / uniform.focal_intensity.max())),
            ("radii at a bound", int(np.sum((radii.radius_m <= cfg["r_min"] + 1e-6) | (radii.radius_m >= cfg["r_max"] - 1e-6)))),
        ],
        columns=["quantity", "value"],
    )  # fmt: skip
    save_table(summary, out, "summary")
    _figures(out, cfg, design.base, best_uniform, optimized)
    print(run.write_results(**cfg))
    return summary


def _field_map(cylinders, cfg, frequency):
    nx, ny = cfg["map_points"]
    half = cfg["side"] * cfg["lattice"] / 2
    x = np.linspace(-half - 1.5, cfg["focus"][0] + 2.0, nx)
    y = np.linspace(-half - 1.0, half + 1.0, ny)
    xx, yy = np.meshgrid(x, y)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    sol = scatter.solve(cylinders, scatter.PlaneWave(0.0), frequency, WORLD.medium, order_tol=cfg["order_tol"])
    field = np.abs(sol.total(pts)) ** 2
    field[cylinders.containing(pts) >= 0] = np.nan
    return x, y, field.reshape(ny, nx)


def _figures(out: Path, cfg, start, uniform, optimized) -> None:
    f0 = float(np.median(cfg["frequencies"]))
    maps = [
        (n, c, _field_map(c, cfg, f0)) for n, c in (("start", start), ("best uniform", uniform), ("design", optimized))
    ]
    vmax = max(np.nanmax(m[2][2]) for m in maps)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    for ax, (name, cyl, (x, y, field)) in zip(axes, maps):
        im = ax.imshow(field, origin="lower", extent=[x[0], x[-1], y[0], y[-1]], cmap="magma", vmin=0, vmax=vmax)
        for c, a in zip(cyl.centers, cyl.radii):
            ax.add_patch(plt.Circle(c, a, color="w", lw=0))
        ax.plot(*cfg["focus"], "c+", ms=12, mew=2)
        ax.set_title(f"{name}: |P|^2 at {f0:g} Hz")
        ax.set_xlabel("x, m")
    axes[0].set_ylabel("y, m")
    fig.colorbar(im, ax=axes, shrink=0.8, label="|P|^2 (free field = 1)")
    save_figure(fig, out / "fields.png", dpi=90)
    band = pd.read_csv(out / "band.csv")
    hist = pd.read_csv(out / "history.csv")
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
    for col, style in (("start", "k:"), ("best_uniform", "C0--"), ("design", "C3-")):
        ax.plot(band.frequency_hz, band[col], style, label=col.replace("_", " "))
    for f in cfg["frequencies"]:
        ax.axvline(f, color="grey", lw=0.6, alpha=0.6)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("focal intensity |P|^2")
    ax.legend()
    ax2.plot(hist.iteration, hist.focal_intensity, "o-", ms=3)
    ax2.set_xlabel("L-BFGS-B iteration")
    ax2.set_ylabel("objective")
    save_figure(fig, out / "band.png", dpi=100)


def render(page) -> str:
    """The results page of a lens folder, from its CSVs and ``results.json``."""
    meta, s, hist, radii = page.meta, page.csv("summary.csv"), page.csv("history.csv"), page.csv("radii.csv")
    freqs = meta["frequencies"]
    band = (
        f"{freqs[0]:g} Hz"
        if len(freqs) == 1
        else f"the mean over {len(freqs)} frequencies, {freqs[0]:g}-{freqs[-1]:g} Hz"
    )
    b = page.csv("band.csv")
    f0 = float(np.median(freqs))
    i0 = int(np.argmin(np.abs(b.frequency_hz - f0)))
    above = (b.design > b.best_uniform).to_numpy()
    lo = hi = i0
    while lo > 0 and above[lo - 1]:
        lo -= 1
    while hi < len(b) - 1 and above[hi + 1]:
        hi += 1
    share = float(above.mean())
    single = len(freqs) == 1
    band_text = (
        f" Over frequency (`band.csv`, {len(b)} frequencies) the design beats the best uniform lattice on the "
        f"contiguous band {b.frequency_hz[lo]:.0f}-{b.frequency_hz[hi]:.0f} Hz about {f0:g} Hz, and at "
        f"{100 * share:.0f} % of the frequencies in all; it peaks at {b.design.max():.3g} at "
        f"{b.frequency_hz[b.design.idxmax()]:.0f} Hz"
        + (": designed at one frequency, the lens is narrowband there." if single else ".")
        if above[i0]
        else f" At {f0:g} Hz the design does **not** beat the best uniform lattice in `band.csv`."
    )
    return page.markdown(
        "A designer's example: a sonic-crystal lens",
        page.provenance(" Computed from `summary.csv`, `history.csv` and `radii.csv` by `studies.lens.render`."),
        f"{meta['side']} x {meta['side']} rigid cylinders on a {meta['lattice']} m square lattice, radii free in "
        f"[{meta['r_min']}, {meta['r_max']}] m (centres fixed), maximizing |P|^2 of the total pressure at "
        f"({meta['focus'][0]:g}, {meta['focus'][1]:g}) m under a unit plane wave along +x at {band} "
        f"(multipole accuracy {meta['order_tol']:g}); L-BFGS-B on the adjoint gradients, {len(hist) - 1} "
        f"iterations. Radii after: {radii.radius_m.min():.3f}-{radii.radius_m.max():.3f} m." + band_text,
        markdown_table("quantity | value", (f"{r.quantity} | {r.value:.4g}" for r in s.itertuples())),
        figure("fields.png"),
        figure("band.png", "band and history"),
    )


FILES = ("summary.csv", "radii.csv", "history.csv", "uniform.csv", "band.csv", "fields.png", "band.png")
STUDY = Study("lens", __doc__, PRESETS, _run, render, FILES, workers="frequencies solved at a time")
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
