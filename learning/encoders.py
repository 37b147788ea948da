"""The encoders shared by AEM and NODE: a CNN over sensor frames and an MLP over the robot state.

- :class:`WaveEncoder`: frames (F, S, S) plus two coordinate channels (x, y in [-1, 1]) through
  stride-2 convolutions, adaptive pooling to 4 x 4 and a hidden layer, to named heads.
- :class:`RobotEncoder`: the normalized robot state to a vector (latent wave-speed coefficients
  for the AEM, control features for NODE), an MLP of the whole state.
- :class:`CylinderSetEncoder`: the same map, built to be invariant under a relabelling of the
  cylinders (Zaheer et al. 2017, *Deep Sets*): each actuated cylinder's (x, y, r) goes through a
  shared MLP, the mean over cylinders through a second one. Identical cylinders scatter the same
  field whatever their labels, so the model need not learn that symmetry from data (P4's state has
  4! labellings of every layout).

- :class:`CylinderPairEncoder`: Deep Sets over the cylinders and over their ordered pairs (a
  relational encoder, Battaglia et al. 2018, *Relational inductive biases*): the pair's offset along
  and across the source ray, its distance and gap, and the interaction phases ``k0 |c_j - c_i|``
  and ``k0 a`` (``a`` the offset along the ray) as cosines and sines, so that the wavelength-scale
  structure of the landscape (the tandem valleys of the suppression optima) is an input, not a
  function a smooth MLP must build from coordinates (the spectral bias of Rahaman et al. 2019).

``ROBOT_ENCODERS`` names them; :func:`build_robot_encoder` picks one (the error lists the names).
"""

from __future__ import annotations

import torch
from torch import nn

from control.scenarios import get_configuration

__all__ = [
    "WaveEncoder",
    "RobotEncoder",
    "CylinderSetEncoder",
    "CylinderPairEncoder",
    "ROBOT_ENCODERS",
    "build_robot_encoder",
    "check_robot_encoder",
    "check_conditioned_encoder",
    "coordinate_channels",
]


def coordinate_channels(images: torch.Tensor) -> torch.Tensor:
    """Append x and y coordinate channels in [-1, 1] to (B, F, S, S) images."""
    b, _, h, w = images.shape
    y = torch.linspace(-1, 1, h, dtype=images.dtype, device=images.device)
    x = torch.linspace(-1, 1, w, dtype=images.dtype, device=images.device)
    yy, xx = torch.meshgrid(y, x, indexing="ij")
    return torch.cat([images, xx.expand(b, 1, h, w), yy.expand(b, 1, h, w)], dim=1)


class WaveEncoder(nn.Module):
    """CNN: (B, F, S, S) -> {head: (B, size)}."""

    def __init__(self, frames: int, channels, hidden: int, heads: dict):
        super().__init__()
        layers, c_in = [], frames + 2
        for c in channels:
            layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1), nn.GELU()]
            c_in = c
        self.conv = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(4), nn.Flatten())
        self.hidden = nn.Sequential(nn.Linear(16 * c_in, hidden), nn.GELU())
        self.heads = nn.ModuleDict({k: nn.Linear(hidden, n) for k, n in heads.items()})

    def forward(self, images: torch.Tensor) -> dict:
        h = self.hidden(self.conv(coordinate_channels(images)))
        return {k: head(h) for k, head in self.heads.items()}


class RobotEncoder(nn.Module):
    """MLP: (..., n) normalized state -> (..., out)."""

    def __init__(self, state_size: int, hidden: int, out: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(state_size, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, out)
        )

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net(state)


class CylinderSetEncoder(nn.Module):
    """Deep Sets over the actuated cylinders: (..., n) normalized state -> (..., out).

    ``rho( mean_j phi(x_j, y_j, r_j) )`` with ``phi``, ``rho`` MLPs. The state's layout is that of
    :class:`control.scenarios.Configuration` (centres ``x0, y0, x1, y1, ...`` then radii, each
    normalized to [-1, 1] by its bounds); a coordinate the robot does not actuate enters as a
    constant (R's fixed centres, divided by the half-width of Omega; the P configurations' common
    radius as 0: a constant feature, whatever its value, only shifts ``phi``'s first bias).
    """

    def __init__(self, config: str, hidden: int, out: int, state_size: int | None = None):
        super().__init__()
        cfg = get_configuration(config)
        if state_size is not None and int(state_size) != cfg.state_size:
            raise ValueError(
                f"configuration {config} has a robot state of {cfg.state_size} values; the dataset says {state_size}"
            )
        self.m, self.actuates = cfg.n_actuated, cfg.actuates
        fixed = (
            torch.tensor(cfg.fixed_centers, dtype=torch.float32) / cfg.world.half_width
            if cfg.actuates == "radii"
            else torch.zeros(0)
        )
        self.register_buffer("fixed_centers", fixed)
        self.phi = nn.Sequential(nn.Linear(3, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU())
        self.rho = nn.Sequential(nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, out))

    def cylinder_features(self, state: torch.Tensor) -> torch.Tensor:
        """(..., n) normalized state -> (..., m, 3) per-cylinder (x, y, r)."""
        lead, m = state.shape[:-1], self.m
        if self.actuates == "radii":
            return torch.cat([self.fixed_centers.expand(*lead, m, 2), state[..., None]], dim=-1)
        centers = state[..., : 2 * m].reshape(*lead, m, 2)
        radii = state[..., 2 * m :, None] if self.actuates == "centers+radii" else torch.zeros_like(centers[..., :1])
        return torch.cat([centers, radii], dim=-1)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.rho(self.phi(self.cylinder_features(state)).mean(dim=-2))


class CylinderPairEncoder(CylinderSetEncoder):
    """Deep Sets over the actuated cylinders and their ordered pairs: (..., n) normalized state -> (..., out).

    ``rho( mean_i phi(f_i) ++ mean_(i,j) psi(g_ij) )``, invariant under a relabelling of the
    cylinders. With ``c`` the centres and ``r`` the radii in metres (the state de-normalized by the
    configuration's bounds; static cylinders take part as the second member of a pair), ``x_s`` the
    source, ``u_i = (c_i - x_s) / |c_i - x_s|`` the source ray at cylinder i, ``L`` the half-width of
    Omega and ``k0 = omega / c0``:

    - ``f_i`` = (x, y, r normalized as the state; ``|c_i - x_s| / L``; ``cos``, ``sin`` of
      ``k0 |c_i - x_s|``: the incident phase);
    - ``g_ij`` with ``d = c_j - c_i``, ``a = d . u_i`` (along the ray), ``p = u_i x d`` (across it):
      (``a / L``, ``p / L``, ``|d| / L``, gap ``(|d| - r_i - r_j) / L``, ``cos``, ``sin`` of
      ``k0 |d|`` and of ``k0 a``).

    The phases are exact functions of the geometry (no data are needed to learn them); a tandem
    pair along the ray has ``p = 0`` and ``a = |d|``. P1 has no pairs: its pair mean is zero. The
    source ``x_s`` is the world's (a buffer) or, for a task-conditioned model, each sample's own
    (``forward(state, source)``): the ray, the incident phase and the distances follow the task.
    """

    PAIR_FEATURES = 8

    def __init__(self, config: str, hidden: int, out: int, state_size: int | None = None):
        super().__init__(config, hidden, out, state_size)
        cfg = get_configuration(config)
        lo, hi = cfg.state_bounds()
        w = cfg.world
        self.register_buffer("lo", torch.tensor(lo, dtype=torch.float32))
        self.register_buffer("hi", torch.tensor(hi, dtype=torch.float32))
        self.register_buffer("source", torch.tensor(w.source_position, dtype=torch.float32))
        static_c = torch.tensor(cfg.static_centers, dtype=torch.float32).reshape(-1, 2)
        self.register_buffer("static_centers", static_c)
        self.register_buffer("static_radii", torch.tensor(cfg.static_radii, dtype=torch.float32).reshape(-1))
        self.scale, self.k0 = float(w.half_width), float(w.wavenumber)
        self.default_radius = float(cfg.default_radius)
        m_all = self.m + len(static_c)
        # ordered pairs (i actuated, j any other cylinder): index j over static-first "all" cylinders
        first = [i for i in range(self.m) for j in range(m_all) if j != len(static_c) + i]
        second = [j for i in range(self.m) for j in range(m_all) if j != len(static_c) + i]
        self.register_buffer("pair_i", torch.tensor(first, dtype=torch.long))
        self.register_buffer("pair_j", torch.tensor(second, dtype=torch.long))
        self.phi = nn.Sequential(nn.Linear(6, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU())
        self.psi = nn.Sequential(nn.Linear(self.PAIR_FEATURES, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU())
        self.rho = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.GELU(), nn.Linear(hidden, out))

    def metric_layout(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Actuated centres (..., m, 2) and radii (..., m) in metres for a normalized state (..., n)."""
        lead, m = state.shape[:-1], self.m
        d = self.lo + (state + 1) * (self.hi - self.lo) / 2
        if self.actuates == "radii":
            return self.fixed_centers.expand(*lead, m, 2) * self.scale, d
        centers = d[..., : 2 * m].reshape(*lead, m, 2)
        if self.actuates == "centers+radii":
            return centers, d[..., 2 * m :]
        return centers, torch.full_like(centers[..., 0], self.default_radius)

    def nearest_surface(self, state: torch.Tensor, source: torch.Tensor) -> torch.Tensor:
        """(...,) m the distance from ``source`` (..., 2) m to the nearest cylinder surface (actuated or
        static), ``min_j |c_j - x_s| - r_j`` >= 0, for a normalized state (..., n): what the incident
        wave crosses before anything scatters."""
        centers, radii = self.metric_layout(state)
        lead = state.shape[:-1]
        all_c = torch.cat([self.static_centers.expand(*lead, -1, 2), centers], dim=-2)
        all_r = torch.cat([self.static_radii.expand(*lead, -1), radii], dim=-1)
        gap = (all_c - source[..., None, :]).norm(dim=-1) - all_r
        return gap.min(dim=-1).values.clamp(min=0.0)

    def forward(self, state: torch.Tensor, source: torch.Tensor | None = None) -> torch.Tensor:
        """``source``: (..., 2) m broadcastable to the state's leading shape, the line source of each
        sample (a task-conditioned model's); None: the world's fixed source (a buffer)."""
        lead = state.shape[:-1]
        centers, radii = self.metric_layout(state)
        ray = centers - self.source if source is None else centers - source[..., None, :]
        dist = ray.norm(dim=-1, keepdim=True)
        phase = self.k0 * dist
        f = torch.cat([self.cylinder_features(state), dist / self.scale, torch.cos(phase), torch.sin(phase)], dim=-1)
        h = self.phi(f).mean(dim=-2)
        if len(self.pair_i) == 0:
            g = torch.zeros_like(h)
        else:
            all_c = torch.cat([self.static_centers.expand(*lead, -1, 2), centers], dim=-2)
            all_r = torch.cat([self.static_radii.expand(*lead, -1), radii], dim=-1)
            u = (ray / dist)[..., self.pair_i, :]
            ci, cj = centers[..., self.pair_i, :], all_c[..., self.pair_j, :]
            d = cj - ci
            a = (d * u).sum(-1)
            p = u[..., 0] * d[..., 1] - u[..., 1] * d[..., 0]
            n = d.norm(dim=-1)
            gap = n - radii[..., self.pair_i] - all_r[..., self.pair_j]
            feats = torch.stack(
                [
                    a / self.scale,
                    p / self.scale,
                    n / self.scale,
                    gap / self.scale,
                    torch.cos(self.k0 * n),
                    torch.sin(self.k0 * n),
                    torch.cos(self.k0 * a),
                    torch.sin(self.k0 * a),
                ],
                dim=-1,
            )
            g = self.psi(feats).mean(dim=-2)
        return self.rho(torch.cat([h, g], dim=-1))


#: name -> constructor ``(spec, hidden, out) -> nn.Module`` for a dataset ``spec``.
ROBOT_ENCODERS = {
    "mlp": lambda spec, hidden, out: RobotEncoder(spec["state_size"], hidden, out),
    "cylinders": lambda spec, hidden, out: CylinderSetEncoder(spec["config"], hidden, out, spec.get("state_size")),
    "pairs": lambda spec, hidden, out: CylinderPairEncoder(spec["config"], hidden, out, spec.get("state_size")),
}


def check_robot_encoder(kind: str) -> str:
    """``kind`` if it names a robot encoder of ``ROBOT_ENCODERS``; otherwise a ValueError listing them."""
    if kind not in ROBOT_ENCODERS:
        raise ValueError(f"unknown robot encoder {kind!r}; valid robot encoders are {sorted(ROBOT_ENCODERS)}")
    return kind


def build_robot_encoder(kind: str, spec: dict, hidden: int, out: int) -> nn.Module:
    """The robot encoder named ``kind`` (one of ``ROBOT_ENCODERS``) for a dataset ``spec``."""
    return ROBOT_ENCODERS[check_robot_encoder(kind)](spec, hidden, out)


#: The robot encoder a task-conditioned model takes: the one that places the source.
CONDITIONED_ENCODER = "pairs"


def check_conditioned_encoder(model) -> None:
    """A ValueError unless a task-conditioned ``model`` has the geometric robot encoder (the one
    that reads the task's source position: the ray, the incident phase, the distances)."""
    if model.task_conditioned and model.robot_encoder != CONDITIONED_ENCODER:
        raise ValueError(
            f"a task-conditioned {model.name} needs the {CONDITIONED_ENCODER!r} robot encoder, which places the "
            f"task's source relative to the cylinders; got {model.robot_encoder!r}"
        )
