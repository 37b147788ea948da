"""Shapes beyond circles: the boundary-integral T-matrices measured, convergence and independent checks.

For each built-in curve (unit circumradius: ellipses 2:1 and 5:1, a rounded rectangle, a five-lobed
star, Colton & Kress's kite, a C-shaped slit resonator) and each kind (soft, rigid, penetrable with
the scenario's material), at each size parameter ``k R``:

- **convergence in the nodes**: the T-matrix at the automatic order on 2n = 16, 24, ... boundary
  nodes against a reference on twice the automatic node count (``convergence.csv``,
  ``convergence.png``): exponential for analytic curves, the rate set by the curve's smallest
  feature (the C-shape's rounded ends);
- **checks** (``checks.csv``): the automatic order and nodes and the seconds they took (the
  fastest of :data:`TIMING_REPEATS` calls, every cache cleared before each), energy conservation
  ``max |S^H S - I|`` (``S = I + 2T``), reciprocity ``max |T_nm - (-1)^(n+m) T_{-m,-n}|`` (both
  relative to ``max |T|``), the circle's closed form (a
  :class:`scatter.curves.CircleCurve` against :mod:`scatter.tmatrix`) and, for the convex analytic
  ellipses, soft and rigid, the far field against the method of fundamental solutions
  (:mod:`scatter._mfs`, independent of the boundary integral).

    python -m studies shapes --quick --out results/shapes
"""

from __future__ import annotations

import json
import math
import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import scatter
from scatter import _mfs
from scatter import boundary_integral as bi
from scatter.curves import CircleCurve, CShape, Ellipse, Kite, Star, Superellipse
from scatter.tmatrix import t_matrix

from ._study import Study, check_names, figure, markdown_table, module_main, presets, save_figure
from .report import save_table

MEDIUM = scatter.Medium(1531.0, 1000.0)
C1, RHO1 = 1032.0, 1000.0  # the scenario's cylinder material
KINDS = ("soft", "rigid", "penetrable")
#: Each curve scaled to a circumradius of 1 m.
CURVES = {
    "circle": CircleCurve(1.0),
    "ellipse 2:1": Ellipse(1.0, 0.5),
    "ellipse 5:1": Ellipse(1.0, 0.2),
    "rounded rectangle": Superellipse(1.0 / 2**0.25, 0.7 / 2**0.25, 4),
    "star n=5 e=0.2": Star(1.0 / 1.2, 0.2, 5),
    "kite": Kite(1.0 / 1.6),
    "C-shape": CShape(0.87, 0.26),
}
#: The far field against the fundamental solutions: convex analytic curves only (the method's
#: least squares turn ill-conditioned for nonconvex ones).
MFS_CURVES = ("ellipse 2:1", "ellipse 5:1")

#: The convergence series stops three node counts after the error falls below this (round-off).
ROUND_OFF = 1e-13

PRESETS = presets(
    dict(curves=list(CURVES), kinds=list(KINDS), ka=[4.1, 10.0]),
    smoke=dict(curves=["circle", "ellipse 2:1"], kinds=["rigid"], ka=[2.0]),
    quick=dict(ka=[4.1]),
)


def _scaled(curve, ka):
    """The wavenumber (rad/m) giving ``k R = ka`` for the curve's circumradius ``R``."""
    return ka / curve.reach


def _interior(kind, k):
    return (k * MEDIUM.sound_speed / C1, MEDIUM.density, RHO1) if kind == "penetrable" else None


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


#: Calls timed per T-matrix, every cache cleared before each; the fastest is reported.
TIMING_REPEATS = 3


def _case(name: str, kind: str, ka: float) -> tuple[list[dict], dict]:
    """Convergence rows and the checks' row of one curve, kind and size parameter."""
    curve = CURVES[name]
    k = _scaled(curve, ka)
    interior = _interior(kind, k)
    seconds = math.inf
    for _ in range(TIMING_REPEATS):  # the fastest: the least disturbed by a shared host's drift
        bi._cached.cache_clear()
        bi._HIGHEST.clear()
        bi._grid.cache_clear()  # the node-count tables too: the time a first call takes
        start = time.perf_counter()
        tm = bi.shape_t_matrix(curve, kind, k, interior=interior)
        seconds = min(seconds, time.perf_counter() - start)
    q = np.arange(-tm.order, tm.order + 1)
    s = np.eye(q.size) + 2 * tm.t
    scale = np.abs(tm.t).max()
    check = dict(
        curve=name,
        kind=kind,
        ka=ka,
        order=tm.order,
        nodes=tm.nodes,
        seconds=seconds,
        unitarity=float(np.abs(s.conj().T @ s - np.eye(q.size)).max()),
        reciprocity=float(np.abs(tm.t - (-1.0) ** (q[:, None] + q[None, :]) * tm.t[::-1, ::-1].T).max() / scale),
        closed_form=math.nan,
        far_field_mfs=math.nan,
    )
    if isinstance(curve, CircleCurve):
        pen = dict(sound_speed=C1, density=RHO1) if kind == "penetrable" else {}
        exact = t_matrix(scatter.Cylinders([[0.0, 0.0]], [curve.radius], kind, **pen), MEDIUM, k, np.array([tm.order]))
        check["closed_form"] = _rel(tm.t, np.diag(exact.t[0]))
    if name in MFS_CURVES and kind != "penetrable":
        angles = np.linspace(0, 2 * np.pi, 73)
        check["far_field_mfs"] = _rel(
            _mfs.t_matrix_far_field(tm.t, 0.3, angles), _mfs.far_field(curve, kind, k, 0.3, angles, sources=160)
        )
    ref_nodes = 2 * tm.nodes
    ref = bi.shape_t_matrix(curve, kind, k, interior=interior, order=tm.order, nodes=ref_nodes).t
    rows, floor = [], 0
    step = 4 if tm.nodes <= 200 else 8
    for nodes in range(16, int(1.25 * tm.nodes) + 1, step):
        t = bi.shape_t_matrix(curve, kind, k, interior=interior, order=tm.order, nodes=nodes).t
        rows.append(dict(curve=name, kind=kind, ka=ka, nodes=nodes, error=_rel(t, ref)))
        floor = floor + 1 if rows[-1]["error"] < ROUND_OFF else 0
        if floor == 3:  # at round-off: the rest of the curve is flat
            break
    return rows, check


def _configure(cfg: dict, args) -> None:
    check_names(cfg["curves"], CURVES, "curve")
    check_names(cfg["kinds"], KINDS, "kind")


def _run(run) -> pd.DataFrame:
    cfg, out = run.cfg, run.out
    parts = out / "cases"
    parts.mkdir(exist_ok=True)
    conv, checks = [], []
    cases = [(c, k, ka) for ka in cfg["ka"] for c in cfg["curves"] for k in cfg["kinds"]]
    with run.timed("cases"):
        for i, (name, kind, ka) in enumerate(cases):
            part = parts / f"case{i:03d}.json"
            if run.args.resume and part.exists():
                saved = json.loads(part.read_text())
            else:
                rows, check = _case(name, kind, ka)
                saved = dict(rows=rows, check=check)
                part.write_text(json.dumps(saved))
                print(f"[{i + 1}/{len(cases)}] {name}, {kind}, kR = {ka:g}: {check['seconds']:.3f} s", flush=True)
            conv += saved["rows"]
            checks.append(saved["check"])
    conv, checks = pd.DataFrame(conv), pd.DataFrame(checks)
    save_table(conv, out, "convergence")
    save_table(checks, out, "checks", floatfmt=".3g")
    _figure(conv, out / "convergence.png")
    run.write_results()
    return checks


def _figure(conv: pd.DataFrame, path) -> None:
    kinds = list(dict.fromkeys(conv.kind))
    sizes = list(dict.fromkeys(conv.ka))
    fig, axes = plt.subplots(
        len(sizes), len(kinds), figsize=(4.2 * len(kinds), 3.4 * len(sizes)), squeeze=False, constrained_layout=True
    )
    for r, ka in enumerate(sizes):
        for c, kind in enumerate(kinds):
            ax = axes[r, c]
            part = conv[(conv.kind == kind) & (conv.ka == ka)]
            for name, grp in part.groupby("curve", sort=False):
                ax.semilogy(grp.nodes, grp.error.clip(lower=1e-17), "o-", ms=2.5, lw=1, label=name)
            ax.axhline(bi.DEFAULT_SHAPE_TOL, color="0.5", ls="--", lw=0.8)
            ax.set_title(f"{kind}, k R = {ka:g}")
            ax.set_xlabel("boundary nodes 2n")
            ax.set_ylabel("relative error of T (max entry)")
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    save_figure(fig, path, dpi=100)


def _fmt(v) -> str:
    return "" if pd.isna(v) else f"{v:.1e}"


def render(page) -> str:
    """The results page of a shapes folder, from ``checks.csv`` and ``convergence.csv``."""
    checks = page.csv("checks.csv")
    rows = [
        f"{r.curve} | {r.kind} | {r.ka:g} | {r.order} | {r.nodes} | {r.seconds:.3f} | {r.unitarity:.1e} | "
        f"{r.reciprocity:.1e} | {_fmt(r.closed_form)} | {_fmt(r.far_field_mfs)}"
        for r in checks.itertuples()
    ]
    worst = {
        q: float(checks[q].max()) for q in ("unitarity", "reciprocity", "closed_form", "far_field_mfs") if q in checks
    }
    under = checks[checks.ka <= 10]
    fast = int((under.seconds < 0.1).sum())
    return page.markdown(
        "Shapes: boundary-integral T-matrices, measured",
        page.provenance(
            f" Tolerance {bi.DEFAULT_SHAPE_TOL:g} (the default); every curve scaled to a circumradius R = 1 m; "
            "computed from `checks.csv` and `convergence.csv` by `studies.shapes.render`."
        ),
        f"Worst over the table: energy conservation {worst['unitarity']:.1e}, reciprocity {worst['reciprocity']:.1e}, "
        f"the circle against its closed form {worst['closed_form']:.1e}, the ellipses' far field against the "
        f"fundamental solutions {worst['far_field_mfs']:.1e} (goals 1e-10, 1e-10, 1e-10 and 1e-8). "
        f"T-matrices within 0.1 s (k R <= 10, caches cleared): **{fast} of {len(under)}**.",
        markdown_table(
            "curve | kind | k R | order | nodes | seconds | max abs(S^H S - I) | reciprocity | closed form | "
            "far field vs MFS",
            rows,
        ),
        "Convergence in the boundary nodes (the T-matrix at its automatic order against twice the automatic "
        "node count; the dashed line is the default tolerance):",
        figure("convergence.png"),
    )


STUDY = Study(
    "shapes",
    __doc__,
    PRESETS,
    _run,
    render,
    ("checks.csv", "convergence.csv", "convergence.png"),
    configure=_configure,
    overrides=dict(
        curves=f"curves to measure, of {list(CURVES)}",
        kinds=f"boundary conditions, of {list(KINDS)}",
        ka="size parameters k R (R the circumradius, 1 m)",
    ),
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
