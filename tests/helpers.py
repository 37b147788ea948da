"""Small helpers shared by the tests (importable because pytest puts tests/ on sys.path)."""

import numpy as np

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
