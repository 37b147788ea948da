"""Confidence intervals for ratios of means over runs and training seeds.

A learned method's runs form a grid: training seed ``k`` (an independently trained model) by run
``r`` (a test layout). Its mean has two sources of spread, the layouts and the training, and the
interval of a ratio of means ``R = mean(a) / mean(b)`` takes both, on the log scale:

- **training seeds**: the per-seed log ratios ``l_k = log(mean_r a_kr / mean_r b_kr)`` (paired
  with the reference's model of the same seed index; against a per-run reference or a constant,
  the reference's mean over the same runs) give the between-seed variance ``s_l^2 / S``;
- **layouts**: a bootstrap over the runs (the same resampled runs for every seed and for the
  reference, so the pairing by layout is kept; Efron & Tibshirani, *An Introduction to the
  Bootstrap*, 1993, Ch. 6) gives the variance of ``log R`` that the choice of test layouts adds;

and the interval is ``R exp(+- t_{S-1} sqrt(s_l^2 / S + var_layouts))``, Student's quantile with
``S - 1`` degrees of freedom for the few training seeds (the normal quantile for one seed, whose
training spread is then unknown and not counted).

Why not the plain two-stage bootstrap (resample seeds, then runs; Davison & Hinkley, *Bootstrap
Methods and their Application*, 1997, Sec. 3.8)? With three training seeds it cannot see the
between-seed variance: resampled means of three values underestimate it by a third and take ten
distinct values, and on data whose seed effects dominate its 95 % percentile interval covered a
known ratio in 73 % of 200 repetitions (146; the same data as ``tests/test_table1.py``'s coverage
test, which this interval passes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["Interval", "ratio_interval", "classify"]


@dataclass(frozen=True)
class Interval:
    """A ratio of means and its confidence interval.

    Attributes:
        ratio: mean(a) / mean(b) on the data.
        low, high: the interval at ``level``.
        level: the interval's coverage, e.g. 0.95.
        seeds, runs: the grid the ratio was computed on.
    """

    ratio: float
    low: float
    high: float
    level: float
    seeds: int
    runs: int

    def text(self, fmt: str = ".2f") -> str:
        return f"{self.ratio:{fmt}} [{self.low:{fmt}}, {self.high:{fmt}}]"


def _grid(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[None]
    if a.ndim != 2 or a.size == 0 or not np.isfinite(a).all():
        raise ValueError(
            f"{name} must be a non-empty (training seeds, runs) or (runs,) array of finite values; got "
            f"shape {np.shape(x)}" + ("" if a.size == 0 else f" with {int((~np.isfinite(a)).sum())} non-finite values")
        )
    return a


def ratio_interval(a, b, *, resamples: int = 10_000, level: float = 0.95, seed: int = 0) -> Interval:
    """The ratio ``mean(a) / mean(b)`` with its confidence interval (module docstring).

    Args:
        a: (S, R) positive values of the method, training seed by run, or (R,) for a method
            without training seeds.
        b: the reference: (S, R) paired with ``a`` (same seed index and run), (R,) one value per
            run, or a positive scalar.
        resamples: bootstrap replicates of the runs.
        level: coverage of the interval, in (0, 1).
        seed: the resampling generator's seed (the interval is reproducible).
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"the interval's level must lie in (0, 1); got {level}")
    if int(resamples) < 100:
        raise ValueError(f"a bootstrap needs at least 100 resamples; got {resamples}")
    a = _grid(a, "a")
    s, r = a.shape
    if np.ndim(b) == 0:
        ref = np.full((s, r), float(b))
        if not np.isfinite(float(b)):
            raise ValueError(f"the reference must be finite; got {b}")
    else:
        ref = np.asarray(b, dtype=float)
        if ref.shape not in ((s, r), (r,)) or not np.isfinite(ref).all():
            raise ValueError(
                f"the reference must be finite, of shape {(s, r)} (paired) or {(r,)} (per run); got {ref.shape}"
            )
        ref = np.broadcast_to(ref, (s, r))
    if (a.mean(axis=1) <= 0).any() or (ref.mean(axis=1) <= 0).any():
        raise ValueError("a ratio of means needs positive means (energies); got a mean <= 0")
    ratio = float(a.mean() / ref.mean())
    per_seed = np.log(a.mean(axis=1) / ref.mean(axis=1))
    between = float(per_seed.var(ddof=1)) / s if s > 1 else 0.0
    rng = np.random.default_rng(seed)
    runs = rng.integers(0, r, (int(resamples), r))
    with np.errstate(divide="ignore"):
        boot = np.log(a[:, runs].mean(axis=(0, 2)) / ref[:, runs].mean(axis=(0, 2)))
    boot = boot[np.isfinite(boot)]
    layouts = float(boot.var(ddof=1)) if r > 1 and boot.size > 1 else 0.0
    q = stats.t.ppf(0.5 + level / 2, s - 1) if s > 1 else stats.norm.ppf(0.5 + level / 2)
    half = float(q * np.sqrt(between + layouts))
    return Interval(ratio, ratio * float(np.exp(-half)), ratio * float(np.exp(half)), float(level), int(s), int(r))


def classify(interval: Interval, threshold: float, want: str) -> str:
    """``"met"`` when the whole interval satisfies ``ratio <want> threshold`` (``want`` one of
    ``"<"``, ``"<="``, ``">"``, ``">="``), ``"missed"`` when the whole interval violates it, else
    ``"not distinguishable"``."""
    lo, hi = interval.low, interval.high
    if want in ("<", "<="):
        ok = hi < threshold if want == "<" else hi <= threshold
        bad = lo >= threshold if want == "<" else lo > threshold
    elif want in (">", ">="):
        ok = lo > threshold if want == ">" else lo >= threshold
        bad = hi <= threshold if want == ">" else hi < threshold
    else:
        raise ValueError(f"unknown comparison {want!r}; valid comparisons are ['<', '<=', '>', '>=']")
    return "met" if ok else ("missed" if bad else "not distinguishable")
