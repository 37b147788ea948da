"""The robot of docs/scenarios.md: its state ``d``, the layout it sets, and the feasibility constraints.

The layout is affine in the state: all centres ``C = C0 + Jc d`` (M, 2) and radii ``R = R0 + Jr d``
(M,), static cylinders included, so velocities of the cylinders are ``Jc a``, ``Jr a`` for ``d' = a``
and layout gradients pull back to the state by ``Jc^T``, ``Jr^T``. Feasibility (beyond the box bounds
of the state) is ``g(d) >= 0`` with one row per pair of cylinders,
``|c_i - c_j| - r_i - r_j - gap``, and per actuated cylinder, ``|c_i - x_s| - r_i - clearance``.
"""

from __future__ import annotations

import numpy as np

from .scenarios import Configuration, get_configuration

__all__ = ["Robot"]


class Robot:
    """State geometry of a configuration (see the module docstring)."""

    def __init__(self, config):
        self.config: Configuration = config if isinstance(config, Configuration) else get_configuration(config)
        cfg = self.config
        self.world = cfg.world
        self.size = cfg.state_size
        self.lower, self.upper = cfg.state_bounds()
        zero = np.zeros(self.size)
        c0, r0 = cfg.layout(zero)
        self.n_cylinders = len(r0)
        jc = np.zeros((2 * self.n_cylinders, self.size))
        jr = np.zeros((self.n_cylinders, self.size))
        for i in range(self.size):
            e = np.zeros(self.size)
            e[i] = 1.0
            c, r = cfg.layout(e)
            jc[:, i], jr[:, i] = (c - c0).ravel(), r - r0
        self.c0, self.r0, self.jc, self.jr = c0, r0, jc, jr
        n_static = len(cfg.static_radii)
        i, j = np.triu_indices(self.n_cylinders, 1)
        keep = (i >= n_static) | (j >= n_static)  # pairs of static cylinders never change
        self._pairs = (i[keep], j[keep])
        self._pair_rows = np.flatnonzero(keep)  # their rows among the configuration's pairs (same order)
        self._movers = np.arange(n_static, self.n_cylinders)
        self.max_step = self.world.max_step
        self.interval = self.world.action_interval
        self.max_rate = self.max_step / self.interval  # m/s per state component

    # -- layout --------------------------------------------------------------------------------
    def centers_radii(self, d) -> tuple[np.ndarray, np.ndarray]:
        d = np.asarray(d, float)
        return (self.c0.ravel() + self.jc @ d).reshape(-1, 2), self.r0 + self.jr @ d

    def cylinders(self, d):
        """The :class:`scatter.Cylinders` of state ``d`` (the world's default material)."""
        return self.config.cylinders(d)

    def rates(self, a) -> tuple[np.ndarray, np.ndarray]:
        """Cylinder velocities (M, 2) m/s and radius rates (M,) m/s for the state rate ``a``."""
        a = np.asarray(a, float)
        return (self.jc @ a).reshape(-1, 2), self.jr @ a

    def pull_back(self, d_centers, d_radii) -> np.ndarray:
        """Gradient with respect to the state from gradients with respect to all centres and radii."""
        return self.jc.T @ np.asarray(d_centers).ravel() + self.jr.T @ np.asarray(d_radii)

    # -- constraints ---------------------------------------------------------------------------
    def constraints(self, d) -> tuple[np.ndarray, np.ndarray]:
        """``g(d)`` (K,) m, feasible when all >= 0, and its Jacobian (K, n) with respect to ``d``.

        The values are the configuration's margins (:meth:`control.scenarios.Configuration.margins`,
        the one owner of the feasibility rule): the gaps of the pairs with an actuated cylinder,
        then the actuated cylinders' source clearances. The Jacobian is theirs by the chain rule
        through the state's affine layout (unit normals of each pair and of each source ray)."""
        margins = self.config.margins(d)
        g = np.concatenate([margins["gap"][self._pair_rows], margins["source"][self._movers]])
        c, _ = self.centers_radii(d)
        i, j = self._pairs
        diff = c[i] - c[j]
        n = diff / np.maximum(np.linalg.norm(diff, axis=1), 1e-300)[:, None]
        jc = self.jc.reshape(self.n_cylinders, 2, self.size)
        jac_pair = np.einsum("kd,kdn->kn", n, jc[i] - jc[j]) - self.jr[i] - self.jr[j]
        m = self._movers
        rel = c[m] - np.array(self.world.source_position)
        ns = rel / np.maximum(np.linalg.norm(rel, axis=1), 1e-300)[:, None]
        jac_src = np.einsum("kd,kdn->kn", ns, jc[m]) - self.jr[m]
        return g, np.concatenate([jac_pair, jac_src])

    def solvable(self, d) -> bool:
        """In the box and every gap at least half the minimum: the T-matrix is well defined there
        (what a design optimizer's line search may probe, :class:`scatter.design.DesignObjective`)."""
        return bool(
            (d >= self.lower).all()
            and (d <= self.upper).all()
            and (self.constraints(d)[0] >= -0.5 * self.world.min_gap).all()
        )

    def violations(self, d) -> list[str]:
        """The feasibility conditions a state breaks, in words (:meth:`control.scenarios.Configuration.violations`)."""
        return self.config.violations(d)

    def is_feasible(self, d) -> bool:
        """The configuration's feasibility test (:meth:`control.scenarios.Configuration.is_feasible`)."""
        return self.config.is_feasible(d)

    def full_speed_toward(self, d, goal) -> np.ndarray:
        """The action (n,) m/s that moves every coordinate towards ``goal`` at full speed, none past it."""
        return np.clip((np.asarray(goal, float) - d) / self.interval, -self.max_rate, self.max_rate)

    def feasible_many(self, states) -> np.ndarray:
        """(...,) bool for states (..., n): :meth:`control.scenarios.Configuration.feasible_many`."""
        return self.config.feasible_many(states)
