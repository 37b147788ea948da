"""The encoders shared by AEM and NODE: a CNN over sensor frames and an MLP over the robot state.

- :class:`WaveEncoder`: frames (F, S, S) plus two coordinate channels (x, y in [-1, 1]) through
  stride-2 convolutions, adaptive pooling to 4 x 4 and a hidden layer, to named heads.
- :class:`RobotEncoder`: the normalized robot state to a vector (latent wave-speed coefficients
  for the AEM, control features for NODE).
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["WaveEncoder", "RobotEncoder", "coordinate_channels"]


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
        self.net = nn.Sequential(nn.Linear(state_size, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(),
                                 nn.Linear(hidden, out))

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net(state)
