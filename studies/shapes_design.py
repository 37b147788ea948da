"""A designer's example with shaped scatterers: the rotation angles of a lattice of rigid C-shaped
(split-ring) resonators optimized to focus a plane wave at a point behind it.

Each resonator is a :class:`scatter.curves.CShape` (a slit ring, its Helmholtz resonance near the
design frequency), its centre fixed on a square lattice whose spacing keeps the circumscribed
circles ``min_gap`` apart (what the T-matrix method needs; turning a shape does not change them), so
the angle bounds are the only constraints (L-BFGS-B on the exact adjoint gradients in the angles,
:func:`scatter.design.optimize_design`). The objective is the intensity ``|P|^2`` of the total
pressure at the focal point under a unit plane wave along +x (free field: 1), at one frequency or
the mean over a band. The references: the unoptimized lattice (every slit facing -x, all angles 0)
and the best of ``random`` layouts of uniformly random angles (seeded by ``--seed``). The
optimization runs from all angles 0 and from the first ``starts`` random layouts; the design is the
best of its ends. Writes ``random.csv``, ``starts.csv`` (each start's value before and after),
``history.csv`` (the objective per iteration of each start), ``angles.csv`` (the layouts),
``band.csv`` (the focal intensity against frequency), ``orders.csv`` (each layout's value at the
a-priori orders the objective takes against the a-posteriori-checked orders), ``summary.csv``, ``fields.png`` (|P| of the
unoptimized and the optimized layouts, the shapes drawn) and ``history.png``. A killed run resumes
with ``--resume``: finished starts are kept, the running one continues from its last iterate.

    python -m studies shapes_design --quick --out results/shapes_design
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import scatter
from control.scenarios import WORLD
from scatter.curves import CShape
from scatter.design import FreeDesign, optimize_design
from scatter.solvers import resolve_orders

from ._study import Study, figure, markdown_table, module_main, presets, save_figure
from .lens import focal_band, focus_objective
from .report import save_table

PRESETS = presets(
    dict(
        side=5, lattice=0.5, ring_radius=0.2, thickness=0.05, half_angle=0.9, min_gap=0.04, focus=(2.5, 0.0),
        frequencies=[550.0], order_tol=1e-8, random=16, starts=3, max_iter=100, band=(450.0, 700.0, 26),
        map_points=(140, 100),
    ),
    smoke=dict(
        side=3, focus=(2.0, 0.0), order_tol=1e-4, random=3, starts=1, max_iter=3, band=(500.0, 600.0, 3),
        map_points=(30, 20),
    ),
    full=dict(frequencies=[530.0, 550.0, 570.0], random=64, starts=7, max_iter=200, band=(400.0, 800.0, 81),
              map_points=(220, 160)),
)  # fmt: skip

#: Each angle moves within +-2 pi rad: the objective is 2 pi-periodic, so every orientation is
#: reachable from any start without the optimizer pressing on a bound.
ANGLE_BOUND = 2 * np.pi


def resonator(cfg: dict) -> CShape:
    """The C-shaped resonator: mean radius, wall thickness (m) and the ring's half-angle in units of pi."""
    return CShape(cfg["ring_radius"], cfg["thickness"], cfg["half_angle"] * np.pi)


def resonator_lattice(cfg: dict) -> scatter.Shapes:
    """``side`` x ``side`` rigid resonators on a square lattice centred at the origin, all angles 0 (every
    slit facing -x, towards the incoming wave); refused where the circumscribed circles come within
    ``min_gap``."""
    ring = resonator(cfg)
    if 2 * ring.reach + cfg["min_gap"] > cfg["lattice"]:
        raise ValueError(
            f"a {cfg['lattice']} m lattice leaves {cfg['lattice'] - 2 * ring.reach:.3g} m between the circumscribed "
            f"circles (radius {ring.reach:.3g} m) of neighbouring resonators < min_gap = {cfg['min_gap']} m: widen "
            "the lattice or shrink the ring"
        )
    xs = (np.arange(cfg["side"]) - (cfg["side"] - 1) / 2) * cfg["lattice"]
    centers = np.array([(x, y) for x in xs for y in xs])
    return scatter.Shapes(ring, centers, 0.0, "rigid")


def focus_problem(cfg: dict, workers: int = 1):
    """The design (angles free within +-ANGLE_BOUND, centres fixed) and its objective (focal intensity,
    :func:`studies.lens.focus_objective`, ``workers`` frequencies at a time)."""
    design = FreeDesign(
        resonator_lattice(cfg),
        move=False,
        rotate=True,
        angle_bounds=(-ANGLE_BOUND, ANGLE_BOUND),
        min_gap=cfg["min_gap"],
    )
    return design, focus_objective(cfg, workers)


def _wrapped(angles) -> np.ndarray:
    """Angles in (-pi, pi] rad."""
    return -np.remainder(-np.asarray(angles) + np.pi, 2 * np.pi) + np.pi


def _random_layouts(cfg: dict, seed: int, m: int) -> np.ndarray:
    """(random, M) uniformly random angles in [-pi, pi) rad."""
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (cfg["random"], m))


def _optimize_start(design, objective, x0, folder: Path, max_iter: int) -> dict:
    """One start's optimization, checkpointed after each iteration to ``folder/checkpoint.npz``
    (continued from there on a resume); its end written to ``folder/done.json``."""
    ckpt = folder / "checkpoint.npz"
    trace, offset, x = [], 0, np.asarray(x0, float)
    if ckpt.exists():
        with np.load(ckpt) as saved:
            x, trace = saved["x"], [tuple(r) for r in saved["trace"]]
        offset = int(trace[-1][0]) if trace else 0
        print(f"  resuming {folder.name} from iteration {offset}")
    else:
        trace = [(0, objective(design.cylinders(x))[0])]

    def keep(iteration, xk, value):
        trace.append((offset + iteration, value))
        tmp = folder / "checkpoint.tmp.npz"
        np.savez(tmp, x=xk, trace=np.array(trace))
        tmp.replace(ckpt)  # atomic: a kill mid-write leaves the last checkpoint

    res = optimize_design(
        design, objective, "maximize", x0=x, method="L-BFGS-B", max_iter=max(1, max_iter - offset), callback=keep
    )
    done = dict(
        x=res.x.tolist(), trace=[list(map(float, r)) for r in trace], value=res.value, message=res.message,
        evaluations=res.evaluations,
    )  # fmt: skip
    (folder / "done.json").write_text(json.dumps(done, indent=1))
    return done


def _run(run) -> pd.DataFrame:
    args, cfg, out = run.args, run.cfg, run.out
    design, objective = focus_problem(cfg, args.workers)
    m = design.size
    randoms = _random_layouts(cfg, args.seed, m)

    with run.timed("random layouts"):
        if not (out / "random.csv").exists():
            values = [objective(design.cylinders(x))[0] for x in randoms]
            save_table(pd.DataFrame(dict(layout=np.arange(len(values)), focal_intensity=values)), out, "random")
    random = pd.read_csv(out / "random.csv")

    starts = [("angles 0", np.zeros(m))] + [
        (f"random {i}", randoms[i]) for i in range(min(cfg["starts"], len(randoms)))
    ]
    ends = []
    with run.timed("optimization"):
        for s, (label, x0) in enumerate(starts):
            folder = out / "starts" / f"start_{s}"
            folder.mkdir(parents=True, exist_ok=True)
            if (folder / "done.json").exists():
                ends.append(json.loads((folder / "done.json").read_text()))
                continue
            print(f"start {s} ({label}) of {len(starts)}", flush=True)
            ends.append(_optimize_start(design, objective, x0, folder, cfg["max_iter"]))
    rows = [
        (s, label, e["trace"][0][1], e["value"], int(e["trace"][-1][0]), e["evaluations"], e["message"])
        for s, ((label, _), e) in enumerate(zip(starts, ends))
    ]
    table = pd.DataFrame(
        rows, columns=["start", "label", "initial", "optimized", "iterations", "evaluations", "message"]
    )
    save_table(table, out, "starts")
    hist = pd.DataFrame(
        [(s, int(i), v) for s, e in enumerate(ends) for i, v in e["trace"]], columns=["start", "iteration", "value"]
    )
    hist.to_csv(out / "history.csv", index=False)
    best = int(table.optimized.idxmax())
    x_design = np.asarray(ends[best]["x"])
    x_random = randoms[int(random.focal_intensity.idxmax())]
    c = design.base.centers
    angles = pd.DataFrame(
        dict(
            shape=np.arange(m), x_m=c[:, 0], y_m=c[:, 1], best_random_rad=x_random, design_rad=_wrapped(x_design),
            design_from_zero_rad=_wrapped(ends[0]["x"]),
        )
    )  # fmt: skip
    save_table(angles, out, "angles")
    layouts = dict(start=design.cylinders(np.zeros(m)), best_random=design.cylinders(x_random))
    layouts["design"] = design.cylinders(x_design)

    with run.timed("band"):
        if not (out / "band.csv").exists():
            columns = {}
            for name, layout in layouts.items():
                f, columns[name] = focal_band(layout, cfg, args.workers)
            save_table(pd.DataFrame(dict(frequency_hz=f, **columns)), out, "band")
    with run.timed("orders check"):
        if not (out / "orders.csv").exists():
            save_table(_orders_check(layouts, cfg), out, "orders")
    summary = pd.DataFrame(
        [
            ("focal intensity, all angles 0", float(table.initial[0])),
            (f"focal intensity, best of {len(random)} random layouts", float(random.focal_intensity.max())),
            ("focal intensity, optimized from angles 0", float(table.optimized[0])),
            (f"focal intensity, design (best of {len(starts)} starts)", float(table.optimized[best])),
            ("design / angles 0", float(table.optimized[best] / table.initial[0])),
            ("design / best random", float(table.optimized[best] / random.focal_intensity.max())),
        ],
        columns=["quantity", "value"],
    )
    save_table(summary, out, "summary")
    with run.timed("figures"):
        _figures(out, cfg, layouts, hist, best)
    print(run.write_results(**cfg, seed=args.seed))
    return summary


def _orders_check(layouts: dict, cfg: dict) -> pd.DataFrame:
    """Each layout's focal intensity (the mean over the design frequencies) at the a-priori orders the
    objective and the band take (``scatter.solvers.resolve_orders(..., checked=False)``) against a
    solve at the orders of the a-posteriori check (``scatter.solve``'s default for shapes), and the
    largest order of each."""
    rows = []
    for name, layout in layouts.items():
        src, values, orders = scatter.PlaneWave(0.0), {"a priori": [], "checked": []}, {"a priori": 0, "checked": 0}
        for f in cfg["frequencies"]:
            k = WORLD.medium.wavenumber(f)
            prior = resolve_orders(layout, src, k, None, cfg["order_tol"], medium=WORLD.medium, checked=False)
            for label, kw in (("a priori", dict(order=prior)), ("checked", dict(order_tol=cfg["order_tol"]))):
                sol = scatter.solve(layout, src, f, WORLD.medium, **kw)
                values[label].append(float(np.abs(sol.total(np.asarray([cfg["focus"]]))[0]) ** 2))
                orders[label] = max(orders[label], int(sol.orders.max()))
        prior, checked = float(np.mean(values["a priori"])), float(np.mean(values["checked"]))
        rows.append(
            dict(
                layout=name, a_priori_order=orders["a priori"], checked_order=orders["checked"],
                focal_intensity_a_priori=prior, focal_intensity_checked=checked,
                relative_difference=abs(prior - checked) / checked,
            )
        )  # fmt: skip
    return pd.DataFrame(rows)


def _field_map(layout, cfg, frequency):
    """|P| of the total field on a grid about the lattice and the focus; NaN inside the
    circumscribed circles (left out: the layer potentials there would cost a near-field quadrature
    per pixel, and the map is of the field around the lattice)."""
    nx, ny = cfg["map_points"]
    half = cfg["side"] * cfg["lattice"] / 2
    x = np.linspace(-half - 1.5, cfg["focus"][0] + 1.5, nx)
    y = np.linspace(-half - 1.0, half + 1.0, ny)
    pts = np.stack([a.ravel() for a in np.meshgrid(x, y)], axis=1)
    inside = (np.linalg.norm(pts[:, None] - layout.centers[None], axis=-1) <= layout.radii[None] * 1.001).any(axis=1)
    sol = scatter.solve(layout, scatter.PlaneWave(0.0), frequency, WORLD.medium, order_tol=cfg["order_tol"])
    field = np.full(len(pts), np.nan)
    field[~inside] = np.abs(sol.total(pts[~inside]))
    return x, y, field.reshape(ny, nx)


def _figures(out: Path, cfg, layouts, hist, best) -> None:
    f0 = float(np.median(cfg["frequencies"]))
    maps = [(name, layouts[name], _field_map(layouts[name], cfg, f0)) for name in ("start", "design")]
    # the resonators' near fields run far above the focus: the scale stops at the 99th percentile
    vmax = max(np.nanpercentile(mp[2], 99) for _, _, mp in maps)
    # inside the circumscribed circles the map is masked (_field_map)
    cmap = plt.get_cmap("magma").with_extremes(bad="0.35")
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.0), constrained_layout=True)
    for ax, (name, layout, (x, y, field)) in zip(axes, maps):
        im = ax.imshow(field, origin="lower", extent=[x[0], x[-1], y[0], y[-1]], cmap=cmap, vmin=0, vmax=vmax)
        for curve, c, a, r in zip(layout.curves, layout.centers, layout.angles, layout.radii):
            ax.add_patch(plt.Polygon(curve.placed(c, a), color="w", lw=0))
            ax.add_patch(plt.Circle(c, r, fill=False, color="0.7", lw=0.5, ls="--"))
            slit = -0.8 * r * np.array([np.cos(a), np.sin(a)])  # a CShape's slit faces -x in its own frame
            ax.plot([c[0], c[0] + slit[0]], [c[1], c[1] + slit[1]], color="c", lw=1.2)
        ax.plot(*cfg["focus"], "c+", ms=12, mew=2)
        ax.set_title(f"{'all angles 0' if name == 'start' else 'optimized angles'}: |P| at {f0:g} Hz (cyan: slits)")
        ax.set_xlabel("x, m")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y, m")
    fig.colorbar(im, ax=axes, shrink=0.8, extend="max", label="|P| (free field = 1)")
    save_figure(fig, out / "fields.png", dpi=120)
    band = pd.read_csv(out / "band.csv")
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
    for col, style in (("start", "k:"), ("best_random", "C0--"), ("design", "C3-")):
        ax.plot(band.frequency_hz, band[col], style, label=col.replace("_", " ").replace("start", "angles 0"))
    for f in cfg["frequencies"]:
        ax.axvline(f, color="grey", lw=0.6, alpha=0.6)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("focal intensity |P|^2")
    ax.legend()
    for s, h in hist.groupby("start"):
        ax2.plot(
            h.iteration, h.value, "o-" if s == best else ".-", ms=3, lw=1.6 if s == best else 0.8, label=f"start {s}"
        )
    ax2.set_xlabel("L-BFGS-B iteration")
    ax2.set_ylabel("focal intensity |P|^2")
    ax2.legend(fontsize=7)
    save_figure(fig, out / "history.png", dpi=100)


def render(page) -> str:
    """The results page of a shapes_design folder, from its CSVs and ``results.json``."""
    meta, s, starts, rnd = page.meta, page.csv("summary.csv"), page.csv("starts.csv"), page.csv("random.csv")
    freqs, band, orders = meta["frequencies"], page.csv("band.csv"), page.csv("orders.csv")
    at = (
        f"{freqs[0]:g} Hz"
        if len(freqs) == 1
        else f"the mean over {len(freqs)} frequencies, {freqs[0]:g}-{freqs[-1]:g} Hz"
    )
    best = int(starts.optimized.idxmax())
    peak = int(band.design.idxmax())
    return page.markdown(
        "A designer's example: turning C-shaped resonators into a lens",
        page.provenance(
            " Computed from `summary.csv`, `starts.csv`, `random.csv`, `band.csv` and `orders.csv` by "
            "`studies.shapes_design.render`."
        ),
        f"{meta['side']} x {meta['side']} rigid C-shaped resonators (mean radius {meta['ring_radius']} m, wall "
        f"{meta['thickness']} m, ring over +-{meta['half_angle']:g} pi rad) on a {meta['lattice']} m square lattice, "
        f"centres fixed, rotation angles free, maximizing |P|^2 of the total pressure at ({meta['focus'][0]:g}, "
        f"{meta['focus'][1]:g}) m under a unit plane wave along +x at {at} (the a-priori multipole orders for "
        f"order_tol = {meta['order_tol']:g}, checked below); "
        f"L-BFGS-B on the adjoint gradients in the angles, at most {meta['max_iter']} iterations from all angles 0 "
        f"and from {len(starts) - 1} of the {len(rnd)} random layouts (seed {meta['seed']}). The design (start "
        f"{best}, {starts.label[best]}) reaches {starts.optimized[best]:.3g}; over the band in `band.csv` it peaks "
        f"at {band.design.max():.3g} at {band.frequency_hz[peak]:.0f} Hz.",
        markdown_table("quantity | value", (f"{r.quantity} | {r.value:.4g}" for r in s.itertuples())),
        markdown_table(
            "start | from | focal intensity before | after | iterations | solves",
            (
                f"{r.start} | {r.label} | {r.initial:.4g} | {r.optimized:.4g} | {r.iterations} | {r.evaluations}"
                for r in starts.itertuples()
            ),
        ),
        "The truncation: the objective, the random layouts and the band are solved at the a-priori orders "
        "(`scatter.solvers.resolve_orders(..., checked=False)`: one estimate per solve, as sweeps and designs "
        "take them); each layout's value against a solve at the orders of the a-posteriori check "
        "(`scatter.solve`'s default for shapes: orders raised by 4 until the scattered coefficients change by "
        f"at most order_tol = {meta['order_tol']:g}), from `orders.csv`:",
        markdown_table(
            "layout | a-priori order | checked order | focal intensity, a priori | checked | relative difference",
            (
                f"{r.layout.replace('_', ' ')} | {r.a_priori_order} | {r.checked_order} | "
                f"{r.focal_intensity_a_priori:.6g} | {r.focal_intensity_checked:.6g} | {r.relative_difference:.2g}"
                for r in orders.itertuples()
            ),
        ),
        figure("fields.png"),
        figure("history.png", "band and history"),
    )


FILES = (
    "summary.csv",
    "starts.csv",
    "random.csv",
    "angles.csv",
    "history.csv",
    "band.csv",
    "orders.csv",
    "fields.png",
    "history.png",
)


def _configure(cfg: dict, args) -> None:
    """Refuse a lattice too tight for its resonators before anything is written."""
    resonator_lattice(cfg)


#: The settings a command line may change (``--side 4``, ``--frequencies 540 560``).
OVERRIDES = dict(
    side="resonators per side of the square lattice",
    lattice="lattice spacing, m",
    frequencies="design frequencies, Hz (the objective is their mean)",
)
WORKERS = "frequencies solved at a time"
STUDY = Study(
    "shapes_design", __doc__, PRESETS, _run, render, FILES, configure=_configure, overrides=OVERRIDES, workers=WORKERS
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
