"""The world of ``docs/scenarios.md`` as importable objects: one table for tests and studies.

Every number of the benchmark world lives here and nowhere else: the medium, the 1 kHz source and
its Gaussian time-domain form, the domain Omega, the focus quadrant, the robot's limits and the
configurations R, P1, P2, P4, F2 with their seeded initial layouts.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import special

from scatter.cylinders import Cylinders
from scatter.medium import Medium
from scatter.region import Rectangle
from scatter.sources import LineSource

__all__ = ["World", "WORLD", "Configuration", "CONFIGURATIONS", "get_configuration", "STREAMS", "stream_rng"]

#: Named streams of random draws (docs/scenarios.md, "Configurations"): datasets draw their initial
#: layouts and random actions from ``train`` (and ``validation``, for tuning); every reported
#: evaluation from ``test``.
STREAMS = ("train", "validation", "test")
#: What a stream's draws are for; each (purpose, stream) pair is its own family of generators.
PURPOSES = ("layout", "policy", "planner", "task")
#: Tolerance (m) of every feasibility condition: bounds, pair gaps, source clearance.
FEASIBILITY_TOL = 1e-12
_STREAM_ROOT = 20261216  # fixed entropy word that tags the project's streams (any constant would do)


def check_stream(stream: str) -> str:
    """``stream`` if it names a stream; otherwise a ValueError listing the valid names."""
    if stream not in STREAMS:
        raise ValueError(f"unknown stream {stream!r}; valid streams are {list(STREAMS)}")
    return stream


def stream_rng(purpose: str, stream: str, *index: int) -> np.random.Generator:
    """The generator of draw ``index`` (non-negative integers, e.g. a seed and a run) of ``purpose``
    in the named ``stream``.

    Each (purpose, stream, index) seeds NumPy's ``SeedSequence`` with its own entropy words
    ``[root, purpose, stream, *index]``; distinct words give independent streams (O'Neill, PCG, 2014;
    NumPy's SeedSequence hashes the whole word list), so no layout or action of one stream is
    drawn again in another.
    """
    if purpose not in PURPOSES:
        raise ValueError(f"unknown draw purpose {purpose!r}; valid purposes are {list(PURPOSES)}")
    check_stream(stream)
    words = [int(i) for i in index]
    if any(w < 0 for w in words):
        raise ValueError(f"stream indices must be non-negative integers; got {list(index)}")
    return np.random.default_rng([_STREAM_ROOT, PURPOSES.index(purpose) + 1, STREAMS.index(stream) + 1, *words])


@dataclass(frozen=True)
class World:
    """The physical world shared by every solver, model and study (docs/scenarios.md, "The world")."""

    medium: Medium = field(default_factory=lambda: Medium(1531.0, 1000.0))
    frequency: float = 1000.0  # Hz
    cylinder_sound_speed: float = 1032.0  # m/s, penetrable default
    cylinder_density: float = 1000.0  # kg/m^3
    half_width: float = 15.0  # Omega = [-15, 15]^2 m
    source_position: tuple = (-10.0, 0.0)  # m
    source_width: float = 0.3  # sigma of the unit-mass Gaussian, m
    ramp_periods: int = 4  # raised-cosine ramp of the time-domain source
    action_interval: float = 1e-3  # s, one robot action
    episode_actions: int = 200
    steady_window: tuple = (0.10, 0.20)  # s, steady-state averaging window
    max_step: float = 0.25  # m per coordinate (or radius) per action
    min_gap: float = 0.1  # m, |c_i - c_j| >= r_i + r_j + min_gap
    source_clearance: float = 1.0  # m, |c_i - xs| >= r_i + source_clearance
    focus_box: tuple | None = None  # (x_min, x_max, y_min, y_max) m of the focus region; None: the quadrant

    @property
    def wavenumber(self) -> float:
        """``k0 = 2 pi f / c0`` in rad/m."""
        return self.medium.wavenumber(self.frequency)

    @property
    def wavelength(self) -> float:
        return self.medium.sound_speed / self.frequency

    @property
    def omega(self) -> float:
        return 2.0 * math.pi * self.frequency

    @property
    def gaussian_factor(self) -> float:
        """``exp(-(k0 sigma)^2 / 2)``: the Gaussian's 2D Fourier transform at ``k0``."""
        return math.exp(-0.5 * (self.wavenumber * self.source_width) ** 2)

    @property
    def source_amplitude(self) -> float:
        """``A`` of ``q = A g(x) ramp(t) cos(w t)``, chosen so that ``|P_inc(0, 0)| = 1``."""
        r = math.hypot(*self.source_position)
        return 1.0 / (self.gaussian_factor * 0.25 * abs(special.hankel1(0, self.wavenumber * r)))

    @property
    def line_strength(self) -> float:
        """Frequency-domain strength ``S = A exp(-(k0 sigma)^2/2)`` of the equivalent line source."""
        return self.source_amplitude * self.gaussian_factor

    def line_source(self) -> LineSource:
        """The frequency-domain source ``S (i/4) H_0^(1)(k0 |x - xs|)``."""
        return LineSource(np.array(self.source_position), amplitude=self.line_strength)

    def cylinders(self, centers, radii, kind="penetrable") -> Cylinders:
        """Cylinders of this world's default material."""
        return Cylinders(centers, radii, kind, sound_speed=self.cylinder_sound_speed, density=self.cylinder_density)

    @property
    def omega_region(self) -> Rectangle:
        """The physical domain ``Omega = [-h, h]^2``."""
        return Rectangle.square(self.half_width)

    @property
    def focus_region(self) -> Rectangle:
        """The focus region: the quadrant ``Q = {x > 0, y > 0}`` within Omega, or ``focus_box`` (a task
        family's region, :mod:`control.families`)."""
        if self.focus_box is not None:
            return Rectangle(*self.focus_box)
        return Rectangle(0.0, self.half_width, 0.0, self.half_width)

    def in_focus(self, points: np.ndarray) -> np.ndarray:
        """Mask (P,) of points in the focus region (the open quadrant ``Q = {x > 0, y > 0}`` within
        Omega by default, else the closed ``focus_box``)."""
        p = np.asarray(points)
        if self.focus_box is not None:
            return Rectangle(*self.focus_box).contains(p)
        return (p[:, 0] > 0) & (p[:, 1] > 0) & (np.abs(p) <= self.half_width).all(axis=1)


WORLD = World()


def _hex_ring(center, radius, start_deg):
    ang = np.deg2rad(start_deg + 60.0 * np.arange(6))
    return np.asarray(center) + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)


@dataclass(frozen=True)
class Configuration:
    """A robot configuration: which cylinders exist, which parameters the robot actuates.

    The robot state ``d`` is the vector of actuated parameters: the radii of the actuated
    cylinders (``actuates="radii"``), their centres flattened as ``x0, y0, x1, y1, ...``
    (``"centers"``), or centres then radii (``"centers+radii"``).
    """

    name: str
    description: str
    actuates: str  # "radii" | "centers" | "centers+radii"
    n_actuated: int
    center_bounds: tuple = (-8.0, 8.0)
    radius_bounds: tuple = (0.2, 1.0)
    default_radius: float = 1.0
    fixed_centers: tuple = ()  # positions of the actuated cylinders when centres are not actuated
    static_centers: tuple = ()  # cylinders that never move nor resize
    static_radii: tuple = ()
    world: World = WORLD

    @property
    def state_size(self) -> int:
        return {"radii": 1, "centers": 2, "centers+radii": 3}[self.actuates] * self.n_actuated

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (state_size,) of the robot state."""
        lo, hi = self._bounds
        return lo.copy(), hi.copy()

    @functools.cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.n_actuated
        c_lo, c_hi = self.center_bounds
        r_lo, r_hi = self.radius_bounds
        parts_lo, parts_hi = [], []
        if "centers" in self.actuates:
            parts_lo.append(np.full(2 * m, c_lo))
            parts_hi.append(np.full(2 * m, c_hi))
        if "radii" in self.actuates:
            parts_lo.append(np.full(m, r_lo))
            parts_hi.append(np.full(m, r_hi))
        return np.concatenate(parts_lo), np.concatenate(parts_hi)

    def split_state(self, state) -> tuple[np.ndarray, np.ndarray]:
        """Centres (m, 2) and radii (m,) of the actuated cylinders for a robot state."""
        d = np.asarray(state, dtype=float)
        if d.shape != (self.state_size,):
            raise ValueError(
                f"configuration {self.name} has a robot state of shape ({self.state_size},); got {d.shape}"
            )
        m = self.n_actuated
        if self.actuates == "radii":
            return np.array(self.fixed_centers, dtype=float), d
        centers = d[: 2 * m].reshape(m, 2)
        radii = d[2 * m :] if self.actuates == "centers+radii" else np.full(m, self.default_radius)
        return centers, radii

    def layout(self, state) -> tuple[np.ndarray, np.ndarray]:
        """Centres (M, 2) and radii (M,) of all cylinders for a robot state, static ones first."""
        centers, radii = self.split_state(state)
        if self.static_centers:
            centers = np.concatenate([np.array(self.static_centers, dtype=float), centers])
            radii = np.concatenate([np.array(self.static_radii, dtype=float), radii])
        return np.asarray(centers, dtype=float), np.asarray(radii, dtype=float)

    def cylinders(self, state) -> Cylinders:
        """All cylinders (static ones first) for a robot state; raises if they overlap."""
        return self.world.cylinders(*self.layout(state))

    def margins(self, state) -> dict:
        """The feasibility conditions of docs/scenarios.md ("The robot") as margins, feasible when every
        entry is >= -FEASIBILITY_TOL (m): ``lower`` = d - lo and ``upper`` = hi - d (n,), ``gap``
        (P,) = |c_i - c_j| - r_i - r_j - min_gap over ``pairs`` (P, 2) of cylinder indices,
        ``source`` (M,) = |c_i - x_s| - r_i - source_clearance. ``state`` must be finite, of the
        state's shape."""
        d = np.asarray(state, dtype=float)
        lo, hi = self._bounds
        if d.shape != lo.shape or not np.isfinite(d).all():
            raise ValueError(
                f"configuration {self.name} has a robot state of {lo.shape[0]} finite values; "
                f"got shape {d.shape}" + ("" if d.shape != lo.shape else f" with values {d.tolist()}")
            )
        centers, radii = self.layout(d)
        gap, source = self._gap_margins(centers, radii)
        return {"lower": d - lo, "upper": hi - d, "gap": gap, "pairs": self._pairs, "source": source}

    def _gap_margins(self, centers, radii):
        """Pair-gap (..., P) and source-clearance (..., M) margins of centres (..., M, 2), radii (..., M)."""
        w = self.world
        i, j = self._pairs[:, 0], self._pairs[:, 1]
        diff = centers[..., i, :] - centers[..., j, :]
        gap = np.sqrt((diff * diff).sum(axis=-1)) - radii[..., i] - radii[..., j] - w.min_gap
        rel = centers - np.asarray(w.source_position)
        source = np.sqrt((rel * rel).sum(axis=-1)) - radii - w.source_clearance
        return gap, source

    def feasible_many(self, states) -> np.ndarray:
        """(...,) bool: :meth:`is_feasible` of every state of ``states`` (..., n), vectorized (the same
        margins, the same tolerance)."""
        d = np.asarray(states, dtype=float)
        if d.shape[-1:] != (self.state_size,):
            raise ValueError(
                f"configuration {self.name} has a robot state of {self.state_size} values; got states "
                f"of shape {d.shape}"
            )
        lead, m = d.shape[:-1], self.n_actuated
        if self.actuates == "radii":
            centers = np.broadcast_to(np.array(self.fixed_centers, dtype=float), lead + (m, 2))
            radii = d
        else:
            centers = d[..., : 2 * m].reshape(lead + (m, 2))
            radii = d[..., 2 * m :] if self.actuates == "centers+radii" else np.full(lead + (m,), self.default_radius)
        if self.static_centers:
            k = len(self.static_radii)
            centers = np.concatenate(
                [np.broadcast_to(np.array(self.static_centers, dtype=float), lead + (k, 2)), centers], axis=-2
            )
            radii = np.concatenate(
                [np.broadcast_to(np.array(self.static_radii, dtype=float), lead + (k,)), radii], axis=-1
            )
        gap, source = self._gap_margins(centers, radii)
        lo, hi = self._bounds
        tol = FEASIBILITY_TOL
        ok = np.isfinite(d).all(axis=-1) & ((d - lo).min(axis=-1) >= -tol) & ((hi - d).min(axis=-1) >= -tol)
        ok &= source.min(axis=-1) >= -tol
        if gap.shape[-1]:
            ok &= gap.min(axis=-1) >= -tol
        return ok

    @functools.cached_property
    def _pairs(self) -> np.ndarray:
        """(P, 2) indices of every pair of cylinders (static ones first)."""
        return np.column_stack(np.triu_indices(self.n_actuated + len(self.static_radii), 1))

    def violations(self, state) -> list[str]:
        """Human-readable list of the feasibility conditions (docs/scenarios.md, "The robot") a state
        breaks: the conditions of :meth:`margins`, formatted."""
        w = self.world
        try:
            m = self.margins(state)
        except ValueError as err:
            return [str(err)]
        d = np.asarray(state, dtype=float)
        lo, hi = self.state_bounds()
        tol = FEASIBILITY_TOL
        out = [
            f"state[{i}] = {d[i]:.4g} outside [{lo[i]:.4g}, {hi[i]:.4g}]"
            for i in np.flatnonzero((m["lower"] < -tol) | (m["upper"] < -tol))
        ]
        out += [
            f"cylinders {a} and {b}: gap {g + w.min_gap:.4g} m < {w.min_gap} m"
            for (a, b), g in zip(m["pairs"], m["gap"])
            if g < -tol
        ]
        out += [
            f"cylinder {a}: {c + w.source_clearance:.4g} m from the source < {w.source_clearance} m"
            for a, c in enumerate(m["source"])
            if c < -tol
        ]
        return out

    def source_reach(self, box) -> float:
        """The smallest source-clearance margin (m) that any state within the bounds could have from a
        source anywhere in ``box`` = (x_min, x_max, y_min, y_max) (a point: x_min = x_max): the
        distance from the box to the nearest place a cylinder's centre can be, minus that cylinder's
        largest radius and the world's ``source_clearance``. Negative: some layout of the bounds
        would break the clearance, so a source there is inside a cylinder's reach."""
        bx0, bx1, by0, by1 = (float(v) for v in box)
        r_hi = self.radius_bounds[1] if "radii" in self.actuates else self.default_radius
        # (centre box, largest radius) of every cylinder: actuated centres anywhere in the bounds,
        # fixed and static centres where they are
        if "centers" in self.actuates:
            lo, hi = self.center_bounds
            places = [((lo, hi, lo, hi), r_hi)]
        else:
            places = [((x, x, y, y), r_hi) for x, y in self.fixed_centers]
        places += [((x, x, y, y), r) for (x, y), r in zip(self.static_centers, self.static_radii)]

        def gap(a, b):  # Euclidean distance between two closed axis-aligned boxes
            dx = max(0.0, a[0] - b[1], b[0] - a[1])
            dy = max(0.0, a[2] - b[3], b[2] - a[3])
            return math.hypot(dx, dy)

        return min(gap((bx0, bx1, by0, by1), c) - r - self.world.source_clearance for c, r in places)

    def is_feasible(self, state) -> bool:
        """Whether a state satisfies every condition of :meth:`margins` (within FEASIBILITY_TOL)."""
        d = np.asarray(state, dtype=float)
        if d.shape != (self.state_size,) or not np.isfinite(d).all():
            return False
        m = self.margins(d)
        return (
            min(m["lower"].min(), m["upper"].min(), m["gap"].min(initial=np.inf), m["source"].min()) >= -FEASIBILITY_TOL
        )

    def relabelings(self, states) -> np.ndarray:
        """(B * m!, n) every state of ``states`` (B, n) with its identical actuated cylinders in every
        order: relabelled cylinders are the same layout. Configurations that actuate radii at fixed
        centres have one labelling."""
        d = np.atleast_2d(np.asarray(states, dtype=float))
        m = self.n_actuated
        if self.actuates == "radii" or m < 2:
            return d.copy()
        out = []
        for perm in itertools.permutations(range(m)):
            p = np.array(perm)
            parts = [d[:, : 2 * m].reshape(-1, m, 2)[:, p].reshape(len(d), -1)]
            if self.actuates == "centers+radii":
                parts.append(d[:, 2 * m :][:, p])
            out.append(np.concatenate(parts, axis=1))
        return np.concatenate(out)

    def closest_distance(self, states, others) -> np.ndarray:
        """(B,) distance (largest state-component difference, m) from each of ``states`` (B, n) to
        the nearest layout of ``others`` (B', n), relabelled cylinders counted as the same layout."""
        from scipy.spatial import cKDTree

        a = np.atleast_2d(np.asarray(states, dtype=float))
        if len(np.atleast_2d(others)) == 0 or np.size(others) == 0:
            return np.full(len(a), np.inf)
        return cKDTree(self.relabelings(others)).query(a, p=np.inf)[0]

    def initial_state(self, run: int, stream: str = "test", seed: int = 0, max_tries: int = 100000) -> np.ndarray:
        """Initial robot state of run ``run`` of the named layout ``stream`` (``train``,
        ``validation`` or ``test``; a dataset of seed ``seed`` draws its own family of the
        training stream): uniform in the bounds, infeasible draws rejected."""
        rng = stream_rng("layout", stream, seed, run)
        lo, hi = self.state_bounds()
        for _ in range(max_tries):
            d = rng.uniform(lo, hi)
            if self.is_feasible(d):
                return d
        raise RuntimeError(f"no feasible initial layout for {self.name} in {max_tries} draws")


_RING_CENTER = (5.0, 0.0)
CONFIGURATIONS = {
    c.name: c
    for c in (
        Configuration(
            name="R",
            description="ring: fixed core r = 2 at (5, 0) and 18 ring cylinders with actuated radii",
            actuates="radii",
            n_actuated=18,
            fixed_centers=tuple(
                map(
                    tuple,
                    np.concatenate(
                        [
                            _hex_ring(_RING_CENTER, 3.5, 0.0),
                            _hex_ring(_RING_CENTER, 4.75, 30.0),
                            _hex_ring(_RING_CENTER, 6.0, 0.0),
                        ]
                    ),
                )
            ),
            static_centers=(_RING_CENTER,),
            static_radii=(2.0,),
        ),
        Configuration(name="P1", description="one cylinder r = 1, centre actuated", actuates="centers", n_actuated=1),
        Configuration(name="P2", description="two cylinders r = 1, centres actuated", actuates="centers", n_actuated=2),
        # beyond the paper: P2 in a smaller square, so that sources 2-3.5 m outside it (the family
        # suppress_near) turn the suppression optimum as they move (docs/experiments/suppress_transfer)
        Configuration(
            name="P2s",
            description="two cylinders r = 1, centres actuated in [-5, 5]^2",
            actuates="centers",
            n_actuated=2,
            center_bounds=(-5.0, 5.0),
        ),
        Configuration(
            name="P4", description="four cylinders r = 1, centres actuated", actuates="centers", n_actuated=4
        ),
        Configuration(
            name="F2", description="two cylinders, centres and radii actuated", actuates="centers+radii", n_actuated=2
        ),
    )
}


def get_configuration(name: str) -> Configuration:
    """The configuration called ``name``; the error lists the valid names."""
    try:
        return CONFIGURATIONS[name]
    except KeyError:
        raise ValueError(f"unknown configuration {name!r}; valid configurations are {sorted(CONFIGURATIONS)}") from None
