"""The fast multipole product against the direct one: one translation product of the iterative
solver (every pair's ``S_jl b_l``), by ``scatter._translation_kernels.translate`` (O(M^2 N^2)) and by
``scatter._fmm.FMMProduct`` (``product="fmm"``, O(M)), with the FMM's error in the solver's balanced
norm; and, if pyfmmlib is installed, one call of its 2D Helmholtz FMM (``hfmm2dparttarg``,
FMMLIB2D) in the proxy-circle form a product through it would take: ``P`` equivalent charges on a
circle in each cylinder and ``P`` check points around each (``P = 32`` for order ``N = 7``: the
representation's aliasing error on the nearest neighbour's check circle is about
``(0.3 / 0.7)^32 ~ 1e-12`` at spacing 1 m), so ``M P`` sources and targets; its conversions
(coefficients to charges, check values to local coefficients) are left out: a lower bound.

Same lattice as ``bench_iterative.py`` (rigid r = 0.3 m, spacing 1 m, 1 kHz), the FMM's tolerance the
GMRES default (``scatter.iterative.DEFAULT_RTOL``), one thread each, all in this process (ratios
measured in one run; the FMM's tree and waves are built once per layout and not timed).

    python benchmarks/bench_fmm.py [--sizes 300 1000 3000] [--orders 7 12]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _machine import best_time, describe  # noqa: E402

PROXY = 32


def case(m: int, order: int, iprecs=(1,)) -> dict:
    from scipy import special

    from scatter._fmm import FMMProduct
    from scatter._translation_kernels import pair_hankels, translate
    from scatter.iterative import DEFAULT_RTOL

    k = 2 * np.pi * 1000.0 / 1531.0
    side = int(np.ceil(np.sqrt(m)))
    x = np.arange(side) * 1.0
    centers = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)[:m]
    h01 = pair_hankels(centers, k)
    rng = np.random.default_rng(0)
    n = np.arange(-order, order + 1)
    b = rng.standard_normal((m, 2 * order + 1)) + 1j * rng.standard_normal((m, 2 * order + 1))
    b /= np.abs(special.hankel1(n, k * 0.3))  # balanced: each wave of its size on its own surface
    direct = translate(centers, h01, k, order, b, False, order)  # compiled before timing
    row = dict(M=m, order=order, direct_s=best_time(lambda: translate(centers, h01, k, order, b, False, order), 2))
    fmm = FMMProduct(centers, np.full(m, 0.3), k, order, DEFAULT_RTOL)
    fast = fmm.apply(b)
    weight = np.abs(special.jv(n, k * 0.3))  # what D T keeps of each output order
    row.update(
        fmm_s=best_time(lambda: fmm.apply(b), 2),
        fmm_error=float(np.abs((fast - direct) * weight).max() / np.abs(direct * weight).max()),
        fmm_depth=fmm.depth,
        fmm_orders="/".join(map(str, fmm.orders)),
    )
    try:
        import pyfmmlib
    except ImportError:
        return row
    ang = 2 * np.pi * np.arange(PROXY) / PROXY
    ring = 0.3 * np.stack([np.cos(ang), np.sin(ang)])
    src = np.ascontiguousarray((centers.T[:, :, None] + ring[:, None, :]).reshape(2, -1))
    trg = np.ascontiguousarray((centers.T[:, :, None] + 1.0001 * ring[:, None, :]).reshape(2, -1))
    q = rng.standard_normal(src.shape[1]) + 0j
    npts = trg.shape[1]
    for iprec in iprecs:

        def call():
            return pyfmmlib.hfmm2dparttarg(
                iprec, k, src, 1, q, 0, q, src, 0, 0, 0, npts, trg, 1, np.zeros(npts, complex), 0,
                np.zeros((2, npts), complex), 0, np.zeros((3, npts), complex),
            )  # fmt: skip

        row[f"pyfmmlib_iprec{iprec}_s"] = best_time(call, 2)
    return row


def main(argv=None) -> pd.DataFrame:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[300, 1000, 3000])
    ap.add_argument("--orders", type=int, nargs="+", default=[7, 12])
    args = ap.parse_args(argv)
    print(f"machine: {describe()}")
    rows = []
    for order in args.orders:
        for m in args.sizes:
            rows.append(case(m, order))
            print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    table["direct / fmm"] = table.direct_s / table.fmm_s
    print("\n" + table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return table


if __name__ == "__main__":
    main()
