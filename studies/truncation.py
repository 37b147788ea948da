"""The automatic truncation against its tolerance: what ``order_tol`` buys, measured.

For each case (a lattice of each kind, nearly touching pairs, a line source close to a cylinder,
mixed radii, a higher frequency) and each tolerance, the orders :func:`scatter.truncation.default_orders`
chooses and the relative errors they leave, against a reference solved with 12 more orders than
the tolerance 1e-14 asks for (at least order 30, at most ``REFERENCE_MAX`` = 110, past the automatic
orders' cap of 80), in:

- ``coefficients``: ``||b - b_ref|| / ||b_ref||`` over every cylinder's scattered coefficients (the
  orders left out count as error);
- ``tscs``: the total scattering cross-section; ``energy``: ``(1/2) int |P_sc|^2`` over a
  rectangle about the cylinders (the line source outside it);
- ``gradient``: ``||g - g_ref|| / ||g_ref||`` of the TSCS's and the energy's gradients with respect
  to every centre and radius (the worse of the two).

And the same with one order fewer on every cylinder, to show that the rule does not spend orders the
tolerance does not ask for. Writes ``accuracy.csv`` (one row per case, tolerance and order offset),
``accuracy.png`` (achieved error against tolerance) and the page.

    python -m studies truncation --quick --out results/truncation
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import scatter
from scatter.truncation import default_orders

from ._study import Study, figure, markdown_table, module_main, presets, save_figure
from .report import save_table

MEDIUM = scatter.Medium(1531.0, 1000.0)
#: Each quantity's achieved error must lie within this factor of the tolerance (issue 29).
WITHIN = 10.0
QUANTITIES = ("coefficients", "tscs", "energy", "gradient")
REFERENCE_TOL, REFERENCE_EXTRA, REFERENCE_MIN = 1e-14, 12, 30
REFINE = 3.0
#: The reference's highest order (the energy's kernels support 126).
REFERENCE_MAX = 110


def _lattice(n, radius, kind, pitch=1.0):
    x = np.arange(n) * pitch
    c = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)
    pen = dict(sound_speed=1032.0, density=1000.0) if kind == "penetrable" else {}
    return scatter.Cylinders(c, np.full(len(c), radius), kind=kind, **pen)


def _cases() -> dict:
    """name -> (cylinders, source, frequency in Hz, energy rectangle)."""
    pen = dict(sound_speed=1032.0, density=1000.0)
    line = lambda x, y: scatter.LineSource(np.array([x, y]))  # noqa: E731
    from control.scenarios import WORLD, get_configuration

    p4 = get_configuration("P4")
    return {
        "the world's P4, layout 3, its line source": (
            p4.cylinders(p4.initial_state(3)),
            WORLD.line_source(),
            WORLD.frequency,
            WORLD.omega_region,
        ),
        "rigid lattice 5 x 5, r 0.3, pitch 1": (
            _lattice(5, 0.3, "rigid"),
            scatter.PlaneWave(0.3),
            1000.0,
            scatter.Rectangle(-1.5, 5.5, -1.5, 5.5),
        ),
        "penetrable lattice 4 x 4, r 0.4, pitch 1": (
            _lattice(4, 0.4, "penetrable"),
            line(-3.0, 1.2),
            1000.0,
            scatter.Rectangle(-1.5, 4.5, -1.5, 4.5),
        ),
        "soft lattice 4 x 4, r 0.3, 5 kHz": (
            _lattice(4, 0.3, "soft"),
            scatter.PlaneWave(0.3),
            5000.0,
            scatter.Rectangle(-1.5, 4.5, -1.5, 4.5),
        ),
        "rigid pair, gap 0.01 a": (
            scatter.Cylinders([[0.0, 0.0], [2.01, 0.0]], [1.0, 1.0], "rigid"),
            line(-4.0, 1.0),
            1000.0,
            scatter.Rectangle(-2.5, 4.5, -2.5, 2.5),
        ),
        "penetrable pair, gap 0.1 a, radii 1 and 0.5": (
            scatter.Cylinders([[0.0, 0.0], [1.6, 0.0]], [1.0, 0.5], "penetrable", **pen),
            line(-4.0, -1.0),
            1000.0,
            scatter.Rectangle(-2.5, 4.5, -2.5, 2.5),
        ),
        "line source 0.1 m from a penetrable cylinder": (
            scatter.Cylinders([[0.0, 0.0], [3.0, 0.5]], [1.0, 1.0], "penetrable", **pen),
            line(-1.1, 0.0),
            1000.0,
            scatter.Rectangle(-0.5, 5.0, -2.5, 2.5),
        ),
        "four mixed radii, the world's scale": (
            scatter.Cylinders(
                [[0.5, 1.2], [2.8, -1.9], [-3.0, -2.5], [4.0, 3.5]], [1.0, 0.7, 0.2, 0.8], "penetrable", **pen
            ),
            line(-10.0, 0.0),
            1000.0,
            scatter.Rectangle(-6.0, 6.0, -6.0, 6.0),
        ),
        "rigid pair, gap 0.001 a, 2 kHz": (
            scatter.Cylinders([[0.0, 0.0], [1.0005, 0.0]], [0.5, 0.5], "rigid"),
            scatter.PlaneWave(0.0),
            2000.0,
            scatter.Rectangle(-1.5, 2.5, -1.5, 2.0),
        ),
    }


PRESETS = presets(
    dict(cases="all", tolerances=[1e-4, 1e-6, 1e-8, 1e-10, 1e-12]),
    smoke=dict(
        cases=["rigid lattice 5 x 5, r 0.3, pitch 1", "line source 0.1 m from a penetrable cylinder"],
        tolerances=[1e-6, 1e-10],
    ),
    full=dict(tolerances=[1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]),
)


def _quantities(cyl, src, f, region, orders) -> dict:
    """The four quantities of a layout solved at ``orders`` (dense solver: the truncation alone)."""
    sol = scatter.solve(cyl, src, f, MEDIUM, order=orders, method="tmatrix")
    sigma, dc, dr = scatter.tscs_gradient(sol)
    energy, ec, er = scatter.region_energy(sol, region, gradient=True, refine=REFINE)
    return dict(
        b=sol.coefficients,
        tscs=sigma,
        energy=energy,
        g_tscs=np.concatenate([dc.ravel(), dr]),
        g_energy=np.concatenate([ec.ravel(), er]),
    )


def _errors(q: dict, ref: dict) -> dict:
    nb, nr = (q["b"].shape[1] - 1) // 2, (ref["b"].shape[1] - 1) // 2
    full = np.zeros_like(ref["b"])
    full[:, nr - nb : nr + nb + 1] = q["b"]
    rel = lambda a, b: float(np.linalg.norm(a - b) / np.linalg.norm(b))  # noqa: E731
    return dict(
        coefficients=rel(full, ref["b"]),
        tscs=abs(q["tscs"] - ref["tscs"]) / abs(ref["tscs"]),
        energy=abs(q["energy"] - ref["energy"]) / abs(ref["energy"]),
        gradient=max(rel(q["g_tscs"], ref["g_tscs"]), rel(q["g_energy"], ref["g_energy"])),
    )


def run_case(name: str, cyl, src, f, region, tolerances) -> list[dict]:
    """Rows of one case: per tolerance, the default orders and one fewer, their errors."""
    k = MEDIUM.wavenumber(f)
    with warnings.catch_warnings():  # the reference goes past the automatic cap where it must
        warnings.simplefilter("ignore", RuntimeWarning)
        ref_orders = np.minimum(
            np.maximum(default_orders(cyl, src, k, REFERENCE_TOL, medium=MEDIUM) + REFERENCE_EXTRA, REFERENCE_MIN),
            REFERENCE_MAX,
        )
    solved = {}  # orders -> quantities: loose tolerances often share the size rule's orders

    def quantities(orders):
        key = tuple(int(v) for v in orders)
        if key not in solved:
            solved[key] = _quantities(cyl, src, f, region, orders)
        return solved[key]

    ref = quantities(ref_orders)
    rows = []
    for tol in tolerances:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            orders = default_orders(cyl, src, k, tol, medium=MEDIUM)
        for offset in (0, -1):
            o = np.maximum(orders + offset, 0)
            err = _errors(quantities(o), ref)
            rows.append(
                dict(
                    case=name,
                    cylinders=len(cyl),
                    frequency_hz=f,
                    tolerance=tol,
                    offset=offset,
                    order_min=int(o.min()),
                    order_max=int(o.max()),
                    unknowns=int(np.sum(2 * o + 1)),
                    reference_order_max=int(ref_orders.max()),
                    capped=bool(caught),
                    **err,
                    worst=max(err.values()),
                )
            )
    return rows


def _configure(cfg: dict, args) -> None:
    if cfg["cases"] == "all":
        cfg["cases"] = list(_cases())


def _run(run) -> pd.DataFrame:
    args, cfg, out = run.args, run.cfg, run.out
    cases, names = _cases(), cfg["cases"]
    parts = out / "cases"
    parts.mkdir(exist_ok=True)
    rows = []
    for i, name in enumerate(names):
        part = parts / f"case{i:02d}.json"
        if args.resume and part.exists():  # of this case and these tolerances: the frame refuses a resume with others
            rows += json.loads(part.read_text())["rows"]
            continue
        case_rows = run_case(name, *cases[name], cfg["tolerances"])
        part.write_text(json.dumps(dict(case=name, tolerances=cfg["tolerances"], rows=case_rows)))
        rows += case_rows
        print(f"[{i + 1}/{len(names)}] {name}", flush=True)
    table = pd.DataFrame(rows)
    save_table(table, out, "accuracy")
    _figure(table, out / "accuracy.png")
    run.write_results(within=WITHIN)
    return table


def _figure(table: pd.DataFrame, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    tol = np.array(sorted(table.tolerance.unique()))
    for ax, offset, title in ((axes[0], 0, "default orders"), (axes[1], -1, "one order fewer on every cylinder")):
        part = table[table.offset == offset]
        ax.fill_between(tol, tol / WITHIN, tol * WITHIN, color="0.85", label=f"within {WITHIN:g}x of the tolerance")
        ax.loglog(tol, tol, "k--", lw=0.8)
        for name, grp in part.groupby("case", sort=False):
            ax.loglog(grp.tolerance, grp.worst.clip(lower=1e-17), "o-", ms=3, lw=1, label=name)
        ax.set_xlabel("order_tol")
        ax.set_ylabel("worst relative error (coefficients, TSCS, energy, gradients)")
        ax.set_title(title)
        ax.invert_xaxis()
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=6, loc="upper right")
    save_figure(fig, path, dpi=100)


def render(page) -> str:
    """The results page of a truncation folder, from ``accuracy.csv`` and ``results.json``."""
    within, t = float(page.meta.get("within", WITHIN)), page.csv("accuracy.csv")
    base, fewer = t[t.offset == 0], t[t.offset == -1]
    hit = (base.worst <= within * base.tolerance) & (base.worst >= base.tolerance / within)
    above = base.worst > within * base.tolerance
    needed = fewer.worst.to_numpy() > base.tolerance.to_numpy()
    rows = []
    for (_, r), (_, q) in zip(base.iterrows(), fewer.iterrows()):
        orders = f"{r.order_min}" if r.order_min == r.order_max else f"{r.order_min}-{r.order_max}"
        rows.append(
            f"{r.case} | {r.tolerance:.0e} | {orders} | {r.coefficients:.1e} | {r.tscs:.1e} | {r.energy:.1e} | "
            f"{r.gradient:.1e} | {r.worst / r.tolerance:.2g} | {q.worst / q.tolerance:.2g}"
        )
    return page.markdown(
        "Truncation: the automatic order against its tolerance",
        page.provenance(
            " Relative errors against a reference 12 orders above the tolerance 1e-14's (at least order 30); "
            "computed from `accuracy.csv` by `studies.truncation.render`."
        ),
        f"With the default orders, the worst of the four quantities lies within {within:g}x of `order_tol` in "
        f"**{int(hit.sum())} of {len(base)}** (case, tolerance) pairs, above it in {int(above.sum())}, below it "
        f"(more accurate than asked by more than {within:g}x) in {int(len(base) - hit.sum() - above.sum())}. "
        f"One order fewer on every cylinder misses the tolerance itself in {int(needed.sum())} of {len(fewer)}.",
        markdown_table(
            "case | order_tol | orders | coefficients | TSCS | energy | gradient | worst / tol | one fewer: worst / tol",
            rows,
        ),
        figure("accuracy.png"),
    )


STUDY = Study("truncation", __doc__, PRESETS, _run, render, ("accuracy.csv", "accuracy.png"), configure=_configure)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
