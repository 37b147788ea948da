"""Small helpers shared by the tests (importable because pytest puts tests/ on sys.path)."""

import numpy as np
import pytest
from scipy import special

import scatter
from control.scenarios import WORLD


def surface_points(cylinders: scatter.Cylinders, j: int, n: int = 64):
    """n points on cylinder j's surface and the outward unit normals there."""
    th = 2 * np.pi * (np.arange(n) + 0.37) / n
    normal = np.stack([np.cos(th), np.sin(th)], axis=1)
    return cylinders.centers[j] + cylinders.radii[j] * normal, normal


def layout(centers, radii, kind="penetrable", c1=None, rho1=None):
    """Cylinders with the scenario material unless told otherwise."""
    return scatter.Cylinders(
        centers,
        radii,
        kind,
        sound_speed=WORLD.cylinder_sound_speed if c1 is None else c1,
        density=WORLD.cylinder_density if rho1 is None else rho1,
    )


def rel(a, b):
    """Relative L2 difference ||a - b|| / ||b||."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def hold_still(env):
    """A user's controller for the generalization protocol (``--controller helpers:hold_still``): it
    reads the task from the observation (a family environment has one) and holds its start."""
    import control

    if "task" not in env.observation_space.spaces:
        raise ValueError("hold_still expects a family environment, whose observation carries the task")
    return control.StaticPolicy(env.action_space)


def closed_form_t(kind, k, a, k1=None, rho0=None, rho1=None, nmax=30):
    """T_n by solving each mode's boundary conditions directly (independent of scatter.tmatrix)."""
    n = np.arange(-nmax, nmax + 1)
    z = k * a
    J, Jp, H, Hp = special.jv(n, z), special.jvp(n, z), special.hankel1(n, z), special.h1vp(n, z)
    if kind == "soft":
        return n, -J / H, None
    if kind == "rigid":
        return n, -Jp / Hp, None
    t, c = np.empty(n.size, complex), np.empty(n.size, complex)
    for i, ni in enumerate(n):
        # unknowns (T, c): J + T H = c J1 ;  (k/rho0)(J' + T H') = (k1/rho1) c J1'
        m = np.array([[H[i], -special.jv(ni, k1 * a)], [k * Hp[i] / rho0, -k1 * special.jvp(ni, k1 * a) / rho1]])
        rhs = np.array([-J[i], -k * Jp[i] / rho0])
        t[i], c[i] = np.linalg.solve(m, rhs)
    return n, t, c


def design_fd_check(design, objective, x, h=1e-6, rel=1e-6):
    """Central differences of a design objective ``J(x)`` (:mod:`scatter.design`) against its
    pulled-back adjoint gradient, each parameter to ``rel`` (or 1e-7 of the largest component); step
    1e-6 (m, or rad for angles): truncation ~1e-12 relative, rounding ~1e-10 of J / h. Returns J(x)."""
    value, dc, dp = objective(design.cylinders(x))
    grad = design.pull_back(dc, dp)
    scale = np.abs(grad).max()
    for k in range(design.size):
        e = np.zeros(design.size)
        e[k] = h
        fd = (objective(design.cylinders(x + e))[0] - objective(design.cylinders(x - e))[0]) / (2 * h)
        assert grad[k] == pytest.approx(fd, rel=rel, abs=1e-7 * scale), k
    return value
