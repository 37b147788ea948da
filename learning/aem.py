"""AEM, the Acoustic Energy Model: encoders + the latent 1D damped wave equation + an energy readout.

- Wave encoder (CNN over the frames and coordinate channels) -> the latent initial condition of the
  total and incident fields (displacement and velocity), the latent source shape ``s(x)`` and the
  damping ``sigma(x) = softplus(.) >= 0`` (the trainable PML), each in a sine basis on Gamma.
- Robot encoder (MLP of the normalized state d) -> a perturbation of the latent wave speed of the
  total field on Gamma (cosine basis at the faces); the incident field keeps the learned background
  speed. With no perturbation the total and incident fields coincide and nothing is scattered:
  scattering comes only from the robot, as in the physics. The speed is evaluated at the states of
  the action boundaries (d' = a) and interpolated linearly in time; it is bounded by the latent
  CFL limit, so integration is always stable.
- Dynamics: :func:`learning.latent.integrate_latent_wave` (no network inside the loop).
- Readout: ``E = sum_x w(x) (z_tot - z_inc)^2 dx`` with ``w = softplus(.) >= 0`` per signal.

``aem_nopml`` is the ablation with ``sigma = 0``. Paper: Shah et al., Sec. III (AEM), Fig. 2.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from .encoders import RobotEncoder, WaveEncoder
from .latent import face_basis, integrate_latent_wave, max_stable_speed, sine_basis
from .model import MODELS, LatentModel

__all__ = ["AEM", "AEMNoPML"]


class AEM(LatentModel):
    name = "aem"
    damping = True

    def __init__(self, spec, norm, preset="cpu"):
        super().__init__(spec, norm, preset)
        n, m = self.size["nodes"], self.size["modes"]
        self.register_buffer("basis", sine_basis(n, m))
        self.register_buffer("faces", face_basis(n, m))
        heads = {"ic": 4 * m, "source": m}
        if self.damping:
            heads["damping"] = m
        self.wave = WaveEncoder(spec["frames"], self.size["channels"], self.size["hidden"], heads)
        self.robot = RobotEncoder(spec["state_size"], self.size["robot_hidden"], m)
        self.background = nn.Parameter(torch.zeros(m))  # incident (background) speed, face basis
        self.readout = nn.Parameter(torch.zeros(2, m))
        self.readout_bias = nn.Parameter(torch.full((2,), -2.0))
        # sigma starts at ~0.1 per period everywhere; the profile is learned
        self.damping_bias = nn.Parameter(torch.tensor(math.log(math.expm1(0.1 / self.latent_steps))))
        self.c_max = max_stable_speed(n, self.latent_steps / self.periods_per_action)
        with torch.no_grad():
            self.wave.heads["ic"].weight.mul_(0.01)
            self.wave.heads["ic"].bias.zero_()

    def _speed2(self, logits):
        c = self.c_max * (0.2 + 0.8 * torch.sigmoid(logits))
        return c * c

    def forward(self, images, states, actions, t0):
        b, h = actions.shape[0], actions.shape[1]
        enc = self.wave(images / self.norm.image)
        ic = (enc["ic"].view(b, 4, -1) @ self.basis).view(b, 2, 2, -1)  # (B, [z, v], [tot, inc], N)
        z0, v0 = ic[:, 0], ic[:, 1]
        source = (enc["source"] @ self.basis)[:, None].expand(-1, 2, -1)
        if self.damping:
            sigma = F.softplus(enc["damping"] @ self.basis + self.damping_bias) * self.latent_steps
        else:
            sigma = torch.zeros_like(z0[:, 0])
        sigma = sigma[:, None].expand(-1, 2, -1)
        bg = self.background @ self.faces  # (N + 1,)
        delta = self.robot(self.normalized_state(states)) @ self.faces  # (B, h + 1, N + 1)
        c2 = torch.stack([self._speed2(bg + delta), self._speed2(bg).expand_as(delta)], dim=1)
        weights = F.softplus(self.readout @ self.basis + self.readout_bias[:, None])
        tau0 = t0 * (self.periods_per_action / (self.steps_per_action * self.spec["dt"]))
        signals, _ = integrate_latent_wave(z0, v0, c2, sigma, source, weights, tau0, self.latent_steps, h,
                                           self.ramp_periods, self.periods_per_action)
        return self.to_output_steps(signals, h)


class AEMNoPML(AEM):
    """The ablation: no damping term (sigma = 0)."""

    name = "aem_nopml"
    damping = False


MODELS["aem"] = AEM
MODELS["aem_nopml"] = AEMNoPML
