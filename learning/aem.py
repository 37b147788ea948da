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
- Readout: ``E = sum_x w(x) (z_tot - z_inc)^2 dx`` with ``w = softplus(.) >= 0`` per signal, zero
  in the absorbing layers (as the physical energies exclude the FDTD's PML).

Architectures (``ARCHITECTURES``; a checkpoint records its own, those written before the record
are architecture 1 and load as they were trained):

- 1: 32 latent nodes, a damping floor of 0.5 per period everywhere (the field's energy e-folds in
  one period at the floor: ``exp(-sigma t)``), readout weights nonzero in the layers, speeds down to
  0.2 of the CFL limit (below the lattice's propagation cut-off), the encoded initial condition in
  latent units.
- 2 (new models): 64 latent nodes (about 10 per latent wavelength at 0.75 of the CFL limit), no
  floor (the learned layers and the learned interior damping carry all the dissipation, the layers
  designed for a reflection of 1e-2 with the rule of :func:`learning.latent.pml_profile`), readout
  masked to the interior, speeds kept above 1.1 times the cut-off of
  :func:`learning.latent.propagation_cutoff`, and the initial condition in output units (divided
  by the square root of the output scale, so that an O(1) encoder output is an O(1) normalized
  energy whatever the calibration).

- 3: architecture 2 with two latent channels: two (total, incident) pairs on Gamma, each with its
  own source shape, background speed, robot speed perturbation, encoded initial condition and
  readout; the signals are the sums over the channels (the damping is shared). One 1D string
  carries one family of paths from the source to the region; two let the model keep, say, the
  direct and the reflected contributions apart (about 5 % more parameters than architecture 2).

Task conditioning (``task_conditioned=True``; a checkpoint records it, those written before are not):
the task vector ``(xs, ys, x_min, x_max, y_min, y_max)`` m of :mod:`control.families` enters in three
places, each where the physics puts it, and nowhere else (the wave encoder sees the field itself):

- the source position ``xs`` in the geometric robot encoder (``pairs``,
  :class:`learning.encoders.CylinderPairEncoder`, the only encoder a conditioned AEM takes): the
  source ray at each cylinder, the incident phase ``k0 |c_i - x_s|`` and the distances;
- the source delay per sample: ``tau_d = softplus(raw) g / g_ref`` with ``g`` the distance (m) from
  the task's source to the nearest cylinder surface at the window's first state and ``g_ref`` the
  distance whose travel time initialized the delay (:func:`earliest_arrival`): a learned slowness
  (periods per metre) times the source-to-layout distance;
- the region box (over the half-width of Omega) in the readout of ``E_focus``: a small MLP adds
  to its weights' sine coefficients and bias, ``w_focus(x) = softplus((c + Delta c(region)) . phi(x)
  + b + Delta b(region))``; its last layer starts at zero, so at initialization the readout is the
  unconditioned one, and for ``suppress`` (region Omega for every task) it stays a constant shift.
  ``E_sc`` integrates over Omega whatever the task: its readout is not modulated.

``aem_nopml`` is the ablation with ``sigma = 0``, ``aem_nolayers`` the one without the absorbing layers
(the learned damping kept). Paper: Shah et al., Sec. III (AEM), Fig. 2.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from control.scenarios import get_configuration

from .encoders import WaveEncoder, build_robot_encoder, check_conditioned_encoder
from .latent import (
    cosine_basis,
    face_basis,
    integrate_latent_wave,
    interior_mask,
    max_stable_speed,
    pml_profile,
    propagation_cutoff,
    sine_basis,
)
from .model import DEFAULT_ROBOT_ENCODER, LATEST_ARCHITECTURE, LatentModel

__all__ = ["AEM", "AEMNoPML", "AEMNoLayers", "ARCHITECTURES"]

PML_FRACTION = 0.15  # of Gamma at each end
PML_DESIGN_SPEED = 0.75  # of the CFL limit: the middle of the speeds architecture 2 allows
#: What differs between the AEM's architectures (module docstring).
ARCHITECTURES = {
    1: dict(nodes=32, reflection=1e-3, floor=0.5, masked_readout=False, speed_floor=None, ic_in_output_units=False),
    2: dict(nodes=64, reflection=1e-2, floor=0.0, masked_readout=True, speed_floor=1.1, ic_in_output_units=True),
}
#: Architecture 3: architecture 2 with two latent channels (module docstring).
ARCHITECTURES[3] = dict(ARCHITECTURES[2], channels=2)
DAMPING_INIT = 0.05  # learned damping above the floor at initialization, per period
DELAY_SAMPLES = 64  # training-stream layouts over which the earliest arrival (the delay's initial value) is taken


#: Hidden width of a task-conditioned AEM's region MLP (the readout's modulation).
REGION_HIDDEN = 32


def earliest_arrival(config: str) -> float:
    """The initial source delay, in periods: the incident wave's earliest arrival at a cylinder,
    ``min (|c_j - x_s| - r_j) / c0``, over the configuration's first ``DELAY_SAMPLES`` layouts of
    the training stream (at least half a period; never the test stream's). R's centres are fixed:
    8 m, 5.3 periods; the P and F layouts can come within ~1-2 m of the source, so their delay
    starts small and is learned."""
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
    damping = True  # the learned damping everywhere on Gamma
    layers = True  # the absorbing layers at both ends of Gamma

    def __init__(
        self,
        spec,
        norm,
        preset="cpu",
        robot_encoder=DEFAULT_ROBOT_ENCODER,
        architecture: int = LATEST_ARCHITECTURE,
        task_conditioned: bool = False,
    ):
        if architecture not in ARCHITECTURES:
            raise ValueError(
                f"unknown AEM architecture {architecture!r}; valid architectures are {sorted(ARCHITECTURES)}"
            )
        super().__init__(spec, norm, preset, robot_encoder, architecture, task_conditioned)
        check_conditioned_encoder(self)
        arch = self.arch = ARCHITECTURES[architecture]
        if preset == "cpu":
            self.size["nodes"] = arch["nodes"]
        n, m = self.size["nodes"], self.size["modes"]
        k = self.channels = arch.get("channels", 1)
        self.register_buffer("basis", sine_basis(n, m))
        self.register_buffer("faces", face_basis(n, m))
        self.register_buffer("node_cosines", cosine_basis(n, m))
        self.wave = WaveEncoder(spec["frames"], self.size["channels"], self.size["hidden"], {"ic": 4 * k * m})
        # one latent channel keeps the shapes of the checkpoints written before channels existed
        shape = (m,) if k == 1 else (k, m)
        self.source = nn.Parameter(0.1 * torch.randn(*shape, generator=torch.Generator().manual_seed(0)))
        self.robot = build_robot_encoder(robot_encoder, spec, self.size["robot_hidden"], k * m)
        self.background = nn.Parameter(torch.zeros(k * m))  # incident (background) speed, face basis
        self.readout = nn.Parameter(torch.zeros(2, m) if k == 1 else torch.zeros(k, 2, m))
        self.readout_bias = nn.Parameter(torch.full((2,), -2.0))
        self.source_delay = nn.Parameter(torch.tensor(math.log(math.expm1(earliest_arrival(spec["config"])))))
        steps_per_period = self.latent_steps / self.periods_per_action
        self.c_max = max_stable_speed(n, steps_per_period)
        # the slowest encoded speed, as a share of c_max (architecture 1: 0.2, below the cut-off)
        self.c_min = (
            0.2
            if arch["speed_floor"] is None
            else arch["speed_floor"] * propagation_cutoff(n, steps_per_period) / self.c_max
        )
        self.register_buffer(
            "readout_mask",
            interior_mask(n, PML_FRACTION) if arch["masked_readout"] else torch.ones(n),
            persistent=False,
        )
        # the PML: a cubic absorbing layer at both ends of Gamma, graded like the FDTD's, with a learned
        # gain, plus a learned profile everywhere (both >= 0); initially DAMPING_INIT per period inside
        if self.damping:
            self.register_buffer(
                "pml_profile",
                pml_profile(
                    n, PML_FRACTION, (0.6 if architecture == 1 else PML_DESIGN_SPEED) * self.c_max, arch["reflection"]
                ),
            )
            self.pml_gain = nn.Parameter(torch.tensor(math.log(math.expm1(1.0))))
            self.damping_bias = nn.Parameter(torch.tensor(math.log(math.expm1(DAMPING_INIT))))
            self.damping_profile = nn.Parameter(torch.zeros(m))
        with torch.no_grad():
            self.wave.heads["ic"].weight.mul_(0.01 if architecture == 1 else 0.1)
            self.wave.heads["ic"].bias.zero_()
        if self.task_conditioned:  # built last: the unconditioned parameters draw as they always did
            self.region = nn.Sequential(nn.Linear(4, REGION_HIDDEN), nn.GELU(), nn.Linear(REGION_HIDDEN, k * (m + 1)))
            with torch.no_grad():
                self.region[-1].weight.zero_()
                self.region[-1].bias.zero_()
            cfg = get_configuration(spec["config"])
            # the distance (m) whose travel time the initial delay is
            self.delay_distance = earliest_arrival(spec["config"]) * cfg.world.medium.sound_speed / cfg.world.frequency

    @property
    def delay(self) -> torch.Tensor:
        """The source delay ``tau_d`` in periods (>= 0)."""
        return F.softplus(self.source_delay)

    def sigma(self) -> torch.Tensor:
        """The damping ``sigma(x)`` (N,) of ``z_tt + sigma z_t = ...``, per latent time unit: the
        absorbing layers' ``softplus(gain) sigma_PML(x)`` (without ``layers``: none), the learned
        ``softplus(profile(x) + bias)`` and architecture 1's floor (without ``damping``: 0)."""
        if not self.damping:
            return torch.zeros_like(self.basis[0])
        sigma = self.arch["floor"] + F.softplus(self.damping_profile @ self.node_cosines + self.damping_bias)
        if self.layers:
            sigma = sigma + F.softplus(self.pml_gain) * self.pml_profile
        return sigma

    def task_delay(self, states: torch.Tensor, task: torch.Tensor) -> torch.Tensor:
        """(B,) the source delay (periods) of a task-conditioned AEM: the learned slowness times the
        distance from each task's source (B, 6) m to the nearest cylinder surface at the first of the
        (B, h + 1, n) states."""
        gap = self.robot.nearest_surface(self.normalized_state(states[:, 0]), task[:, :2])
        return self.delay * (gap / self.delay_distance)

    def readout_weights(self, task: torch.Tensor | None = None) -> torch.Tensor:
        """The readout weights ``w(x) >= 0`` (zero in the layers): (2, N) or (K, 2, N); for a
        task-conditioned AEM given a task (B, 6) m, (B, K, 2, N) with ``E_focus``'s set by the region."""
        logits = self.readout @ self.basis + self.readout_bias[:, None]
        if task is None:
            return F.softplus(logits) * self.readout_mask
        k, m = self.channels, self.basis.shape[0]
        mod = self.region(self.normalized_task(task[:, 2:])).view(-1, k, m + 1)  # (B, K, m + 1)
        focus = mod[..., :m] @ self.basis + mod[..., m:]  # (B, K, N)
        logits = logits.view(1, k, 2, -1).expand(len(task), -1, -1, -1)
        logits = torch.stack([logits[:, :, 0], logits[:, :, 1] + focus], dim=2)
        return F.softplus(logits) * self.readout_mask

    def _speed2(self, logits):
        c = self.c_max * (self.c_min + (1 - self.c_min) * torch.sigmoid(logits))
        return c * c

    def forward(self, images, states, actions, t0, cold=None, task=None):
        if self.task_conditioned:
            task = self.checked_task(task, actions.shape[0]).to(actions.dtype)
        elif task is not None:
            raise ValueError(f"this {self.name} is not task-conditioned: it takes no task (predict ignores one)")
        b, h = actions.shape[0], actions.shape[1]
        cold = (t0 <= 0) if cold is None else cold  # at t = 0 there is no field yet: start at rest
        n, k = self.basis.shape[-1], self.channels
        # channels ordered (total_0, incident_0, total_1, incident_1, ...)
        if bool(cold.all()):  # every sample starts at rest: the encoder's output would be multiplied by 0
            ic = self.basis.new_zeros(b, 2, 2 * k, n)
        else:
            enc = self.wave(images / self.norm.image)["ic"]  # (B or 1, 4 K m): one image serves every sample
            m = enc.shape[-1] // (4 * k)
            ic = (enc.view(-1, k, 4, m) @ self.basis).view(-1, k, 2, 2, n)  # (., K, z|v, total|incident, N)
            ic = ic.transpose(1, 2).reshape(-1, 2, 2 * k, n).expand(b, -1, -1, -1)
            if self.arch["ic_in_output_units"]:  # energies scale as z^2 exp(log_scale)
                ic = ic * torch.exp(-0.5 * self.log_scale.mean())
            if cold.any():  # a cold start: the latent field at rest (exact at t = 0, before the source)
                ic = ic * (~cold).to(ic.dtype)[:, None, None, None]
        z0, v0 = ic[:, 0], ic[:, 1]
        source = (self.source.view(k, -1) @ self.basis).repeat_interleave(2, dim=0).expand(b, 2 * k, -1)
        sigma = self.sigma().to(z0).expand(b, 2 * k, -1)
        bg = self.background.view(k, -1) @ self.faces  # (K, N + 1)
        if self.task_conditioned:  # each sample's source: (B, 1, 2) over the h + 1 states
            delta = self.robot(self.normalized_state(states), task[:, None, :2])
        else:
            delta = self.robot(self.normalized_state(states))  # (B, h + 1, K m)
        delta = delta.view(*delta.shape[:-1], k, -1) @ self.faces  # (B, h + 1, K, N + 1)
        c2 = torch.stack([self._speed2(bg + delta), self._speed2(bg).expand_as(delta)], dim=3)  # (B, h+1, K, 2, N+1)
        c2 = c2.flatten(2, 3).transpose(1, 2)  # (B, 2 K, h + 1, N + 1)
        if self.task_conditioned:
            weights = self.readout_weights(task)
            delay = self.task_delay(states, task)
        else:
            weights = F.softplus(self.readout @ self.basis + self.readout_bias[:, None]) * self.readout_mask
            delay = self.delay
        tau0 = t0 * (self.periods_per_action / (self.steps_per_action * self.spec["dt"])) - delay
        signals, _ = integrate_latent_wave(
            z0, v0, c2, sigma, source, weights, tau0, self.latent_steps, h, self.ramp_periods, self.periods_per_action
        )
        return self.to_output_steps(signals, h)


class AEMNoPML(AEM):
    """The ablation: no damping term (sigma = 0)."""

    name = "aem_nopml"
    damping = False


class AEMNoLayers(AEM):
    """The ablation of the absorbing layers alone: the learned damping (and architecture 1's floor)
    kept, the layers' term ``softplus(gain) * sigma_PML(x)`` removed (its gain stays, unused)."""

    name = "aem_nolayers"
    layers = False
