"""AEM, the Acoustic Energy Model: encoders + the latent 1D damped wave equation + an energy readout.

- Wave encoder (CNN over the frames and coordinate channels) -> the latent initial condition of the
  total and incident fields (displacement and velocity), in a sine basis on Gamma.
- The latent source shape ``s(x)`` (sine basis) and the damping ``sigma(x) >= 0``, the trainable
  PML: a cubic absorbing layer at both ends of Gamma graded like the FDTD's (learned gain) plus a
  learned profile in a cosine basis. They are properties of the world, not of the wave's state, so
  they are learned parameters rather than encoder outputs (the paper encodes them from the image;
  here the frames at t = 0 are blank, and an encoded source would change with them). The layers
  make Gamma an open domain, as the FDTD's PML does for Omega: energy driven in by the source
  leaves through them, so the latent fields settle to a steady state set by the robot instead of
  accumulating, which is what lets a model trained on 20 actions run for 200.
- Robot encoder (MLP of the normalized state d) -> a perturbation of the latent wave speed of the
  total field on Gamma (cosine basis at the faces); the incident field keeps the learned background
  speed. With no perturbation the total and incident fields coincide and nothing is scattered:
  scattering comes only from the robot, as in the physics. The speed is evaluated at the states of
  the action boundaries (d' = a) and interpolated linearly in time; it is bounded by the latent
  CFL limit, so integration is always stable.
- A learned source delay ``tau_d >= 0`` (periods): the latent source is ``q(tau - tau_d)``. In the
  physics nothing is scattered until the incident wave reaches the cylinders (about 5 ms from
  (-10, 0) to the nearest cylinders of R's ring, 6.5 ms to the centre of Omega), a travel time that
  a 1D latent domain of learned speed does not otherwise have to reproduce; without it the
  predicted switch-on led the truth by about 8 actions. One delay per model: for P and F layouts,
  whose cylinders lie anywhere from ~1 to ~18 m from the source, it is a typical value, and the
  encoded state carries the rest.
- Dynamics: :func:`learning.latent.integrate_latent_wave` (no network inside the loop).
- Readout: ``E = sum_x w(x) (z_tot - z_inc)^2 dx`` with ``w = softplus(.) >= 0`` per signal (sine
  basis: zero in the layers, as the physical energies exclude the PML).

``aem_nopml`` is the ablation with ``sigma = 0``. Paper: Shah et al., Sec. III (AEM), Fig. 2.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .encoders import WaveEncoder, build_robot_encoder
from .latent import cosine_basis, face_basis, integrate_latent_wave, max_stable_speed, pml_profile, sine_basis
from .model import DEFAULT_ROBOT_ENCODER, MODELS, LatentModel

__all__ = ["AEM", "AEMNoPML"]

PML_FRACTION = 0.15  # of Gamma at each end
PML_REFLECTION = 1e-3  # design reflection of the latent layer at its initial gain
DAMPING_FLOOR = 0.5  # per period, everywhere: the latent field forgets its initial condition within
#                      a few periods (energy e-folds in 5), so in a 20-action window the source and
#                      the robot, not the encoded state, must set the energy: a model that only
#                      propagated its initial condition would fit windows and fail long rollouts
DAMPING_INIT = 0.05  # learned damping above the floor at initialization, per period
DELAY_SAMPLES = 64  # training-stream layouts over which the earliest arrival (the delay's initial value) is taken
NO_DELAY = -30.0  # the delay's raw value in checkpoints written before it existed (softplus ~ 1e-13)


def earliest_arrival(config: str) -> float:
    """The initial source delay, in periods: the incident wave's earliest arrival at a cylinder,
    ``min (|c_j - x_s| - r_j) / c0``, over the configuration's first ``DELAY_SAMPLES`` layouts of
    the training stream (at least half a period; never the test stream's). R's centres are fixed:
    8 m, 5.3 periods; the P and F layouts can come within ~1-2 m of the source, so their delay
    starts small and is learned."""
    from scatter.scenarios import get_configuration

    cfg = get_configuration(config)
    world = cfg.world
    xs = np.asarray(world.source_position, float)
    gap = math.inf
    for seed in range(DELAY_SAMPLES):
        cyl = cfg.cylinders(cfg.initial_state(seed, "train"))
        gap = min(gap, float(np.min(np.linalg.norm(cyl.centers - xs, axis=1) - cyl.radii)))
    return max(0.5, gap / world.medium.sound_speed * world.frequency)


class AEM(LatentModel):
    name = "aem"
    damping = True

    def __init__(self, spec, norm, preset="cpu", robot_encoder=DEFAULT_ROBOT_ENCODER):
        super().__init__(spec, norm, preset, robot_encoder)
        n, m = self.size["nodes"], self.size["modes"]
        self.register_buffer("basis", sine_basis(n, m))
        self.register_buffer("faces", face_basis(n, m))
        self.register_buffer("node_cosines", cosine_basis(n, m))
        self.wave = WaveEncoder(spec["frames"], self.size["channels"], self.size["hidden"], {"ic": 4 * m})
        self.source = nn.Parameter(0.1 * torch.randn(m, generator=torch.Generator().manual_seed(0)))
        self.robot = build_robot_encoder(robot_encoder, spec, self.size["robot_hidden"], m)
        self.background = nn.Parameter(torch.zeros(m))  # incident (background) speed, face basis
        self.readout = nn.Parameter(torch.zeros(2, m))
        self.readout_bias = nn.Parameter(torch.full((2,), -2.0))
        self.source_delay = nn.Parameter(torch.tensor(math.log(math.expm1(earliest_arrival(spec["config"])))))
        self.c_max = max_stable_speed(n, self.latent_steps / self.periods_per_action)
        # the PML: a cubic absorbing layer at both ends of Gamma, graded like the FDTD's, with a learned
        # gain, plus a learned profile everywhere (both >= 0); initially DAMPING_INIT per period inside
        if self.damping:
            self.register_buffer("pml_profile", pml_profile(n, PML_FRACTION, 0.6 * self.c_max, PML_REFLECTION))
            self.pml_gain = nn.Parameter(torch.tensor(math.log(math.expm1(1.0))))
            self.damping_bias = nn.Parameter(torch.tensor(math.log(math.expm1(DAMPING_INIT))))
            self.damping_profile = nn.Parameter(torch.zeros(m))
        with torch.no_grad():
            self.wave.heads["ic"].weight.mul_(0.01)
            self.wave.heads["ic"].bias.zero_()

    @property
    def delay(self) -> torch.Tensor:
        """The source delay ``tau_d`` in periods (>= 0)."""
        return F.softplus(self.source_delay)

    def _speed2(self, logits):
        c = self.c_max * (0.2 + 0.8 * torch.sigmoid(logits))
        return c * c

    def forward(self, images, states, actions, t0, cold=None):
        b, h = actions.shape[0], actions.shape[1]
        enc = self.wave(images / self.norm.image)
        ic = (enc["ic"].view(b, 4, -1) @ self.basis).view(b, 2, 2, -1)  # (B, [z, v], [tot, inc], N)
        cold = (t0 <= 0) if cold is None else cold  # at t = 0 there is no field yet: start at rest
        if cold.any():  # a cold start: the latent field at rest (exact at t = 0, before the source)
            ic = ic * (~cold).to(ic.dtype)[:, None, None, None]
        z0, v0 = ic[:, 0], ic[:, 1]
        source = (self.source @ self.basis).expand(b, 2, -1)
        if self.damping:
            sigma = (F.softplus(self.pml_gain) * self.pml_profile
                     + DAMPING_FLOOR + F.softplus(self.damping_profile @ self.node_cosines + self.damping_bias))
        else:
            sigma = torch.zeros_like(z0[0, 0])
        sigma = sigma.expand(b, 2, -1)
        bg = self.background @ self.faces  # (N + 1,)
        delta = self.robot(self.normalized_state(states)) @ self.faces  # (B, h + 1, N + 1)
        c2 = torch.stack([self._speed2(bg + delta), self._speed2(bg).expand_as(delta)], dim=1)
        weights = F.softplus(self.readout @ self.basis + self.readout_bias[:, None])
        tau0 = t0 * (self.periods_per_action / (self.steps_per_action * self.spec["dt"])) - self.delay
        signals, _ = integrate_latent_wave(z0, v0, c2, sigma, source, weights, tau0, self.latent_steps, h,
                                           self.ramp_periods, self.periods_per_action)
        return self.to_output_steps(signals, h)


class AEMNoPML(AEM):
    """The ablation: no damping term (sigma = 0)."""

    name = "aem_nopml"
    damping = False


MODELS["aem"] = AEM
MODELS["aem_nopml"] = AEMNoPML
