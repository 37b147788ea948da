"""Input validation shared by the physical dataclasses; errors speak physics."""

from __future__ import annotations

import numpy as np


def finite_array(name: str, value, shape_hint: str) -> np.ndarray:
    """Convert ``value`` to a float array and reject NaN or infinity, naming the entries."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be real numbers {shape_hint}; got {value!r}") from exc
    bad = ~np.isfinite(arr)
    if bad.any():
        where = np.argwhere(bad).tolist() if arr.ndim else "the value"
        raise ValueError(f"{name} must be finite {shape_hint}; non-finite entries at {where}: {arr[bad]}")
    return arr


def positive_scalar(name: str, value, unit: str) -> float:
    """A finite, strictly positive scalar in ``unit``."""
    arr = finite_array(name, value, f"(a scalar in {unit})")
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a scalar in {unit}; got shape {arr.shape}")
    if arr <= 0:
        raise ValueError(
            f"{name} must be positive (in {unit}); got {float(arr)!r}. "
            "Wave propagation with a non-positive "
            f"{name.replace('_', ' ')} is not defined."
        )
    return float(arr)


def centers_array(value) -> np.ndarray:
    """Scatterer centres as a finite (M, 2) float array, M >= 1 (a single (2,) centre is accepted)."""
    centers = finite_array("centers", value, "of shape (M, 2) in m")
    if centers.ndim == 1 and centers.shape == (2,):
        centers = centers[None, :]
    if centers.ndim != 2 or centers.shape[1] != 2 or centers.shape[0] == 0:
        raise ValueError(f"centers must have shape (M, 2) with M >= 1, in m; got shape {centers.shape}")
    return centers


def frozen(arr: np.ndarray) -> np.ndarray:
    """Return a read-only view so frozen dataclasses stay frozen."""
    arr = np.array(arr)
    arr.setflags(write=False)
    return arr


def points_array(points) -> np.ndarray:
    """Evaluation points as a finite (P, 2) float array (a single (2,) point is accepted)."""
    pts = finite_array("points", points, "of shape (P, 2) in metres")
    if pts.ndim == 1 and pts.shape == (2,):
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (P, 2) in metres; got shape {pts.shape}")
    return pts
