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

``ROBOT_ENCODERS`` names both; :func:`build_robot_encoder` picks one (the error lists the names).
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = [
    "WaveEncoder",
    "RobotEncoder",
    "CylinderSetEncoder",
    "ROBOT_ENCODERS",
    "build_robot_encoder",
    "check_robot_encoder",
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
    :class:`scatter.scenarios.Configuration` (centres ``x0, y0, x1, y1, ...`` then radii, each
    normalized to [-1, 1] by its bounds); a coordinate the robot does not actuate enters as a
    constant (R's fixed centres, divided by the half-width of Omega; the P configurations' common
    radius as 0: a constant feature, whatever its value, only shifts ``phi``'s first bias).
    """

    def __init__(self, config: str, hidden: int, out: int, state_size: int | None = None):
        super().__init__()
        from scatter.scenarios import get_configuration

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


#: name -> constructor ``(spec, hidden, out) -> nn.Module`` for a dataset ``spec``.
ROBOT_ENCODERS = {
    "mlp": lambda spec, hidden, out: RobotEncoder(spec["state_size"], hidden, out),
    "cylinders": lambda spec, hidden, out: CylinderSetEncoder(spec["config"], hidden, out, spec.get("state_size")),
}


def check_robot_encoder(kind: str) -> str:
    """``kind`` if it names a robot encoder of ``ROBOT_ENCODERS``; otherwise a ValueError listing them."""
    if kind not in ROBOT_ENCODERS:
        raise ValueError(f"unknown robot encoder {kind!r}; valid robot encoders are {sorted(ROBOT_ENCODERS)}")
    return kind


def build_robot_encoder(kind: str, spec: dict, hidden: int, out: int) -> nn.Module:
    """The robot encoder named ``kind`` (one of ``ROBOT_ENCODERS``) for a dataset ``spec``."""
    return ROBOT_ENCODERS[check_robot_encoder(kind)](spec, hidden, out)
