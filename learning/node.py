"""NODE: the neural-ODE baseline with the AEM's encoders and outputs, and an MLP as its dynamics.

``dz/dtau = f_theta(z, r(tau), q(tau), ramp(tau))`` for a latent vector ``z`` (D,), where ``r`` are
the robot encoder's features of the state (interpolated linearly within an action, d' = a) and
``q`` the source's time function; integrated by the explicit midpoint rule at the FDTD's steps;
readout ``softplus(W z + b)`` per signal. The hidden width of ``f_theta`` is chosen so that the
parameter count is within 10 % of the AEM of the same preset (Chen et al. 2018, neural ODEs).

Task conditioning (``task_conditioned=True``): the same information as the AEM's, the normalized
task vector (over the half-width of Omega) concatenated to the dynamics' inputs,
``f_theta(z, r, q, ramp, task / L)``, and the task's source in the geometric robot encoder
(``pairs``, the only one a conditioned NODE takes). The width is matched to the conditioned AEM's
parameter count.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from .encoders import WaveEncoder, build_robot_encoder, check_conditioned_encoder
from .latent import source_drive
from .model import DEFAULT_ROBOT_ENCODER, LATEST_ARCHITECTURE, PRESETS, TASK_SIZE, LatentModel, parameter_count

__all__ = ["NODE"]


class NODE(LatentModel):
    name = "node"

    def __init__(
        self,
        spec,
        norm,
        preset="cpu",
        width: int | None = None,
        robot_encoder=DEFAULT_ROBOT_ENCODER,
        architecture: int = LATEST_ARCHITECTURE,
        budget=None,
        task_conditioned: bool = False,
    ):
        """``width``: the dynamics' hidden width; or None and ``budget``, a parameter count to match
        (:meth:`matching_width`), or a function returning it (``learning.build_model`` passes the
        AEM's of the same preset, encoders and architecture)."""
        if width is None and budget is None:
            raise ValueError("a NODE needs its hidden width or a parameter budget to match; got neither")
        if width is not None and (isinstance(width, bool) or int(width) < 1):
            raise ValueError(f"a NODE's hidden width must be a positive integer; got {width!r}")
        super().__init__(spec, norm, preset, robot_encoder, architecture, task_conditioned)
        check_conditioned_encoder(self)
        m = self.size["modes"]
        self.latent = 2 * m
        self.wave = WaveEncoder(spec["frames"], self.size["channels"], self.size["hidden"], {"z0": self.latent})
        self.robot = build_robot_encoder(robot_encoder, spec, self.size["robot_hidden"], m)
        if width is None:  # sized here, after the encoders' draws: the initial weights of the runs before
            target = budget() if callable(budget) else budget
            width = self.matching_width(int(target), spec, norm, preset, robot_encoder, self.task_conditioned)
        self.width = width = int(width)
        extra = TASK_SIZE if self.task_conditioned else 0  # the normalized task among the inputs
        self.dynamics = nn.Sequential(
            nn.Linear(self.latent + m + 2 + extra, width),
            nn.Tanh(),
            nn.Linear(width, width),
            nn.Tanh(),
            nn.Linear(width, self.latent),
        )
        self.readout = nn.Linear(self.latent, 2)
        with torch.no_grad():
            self.dynamics[-1].weight.mul_(0.1)

    @classmethod
    def matching_width(cls, target: int, spec, norm, preset, robot_encoder, task_conditioned: bool = False) -> int:
        """Hidden width whose parameter count is closest to ``target`` (the AEM's of the same preset,
        encoders and architecture: the same budget). Architectures 1 and 2 have the same AEM count
        (they differ in grid and damping, not in parameters), so NODE checkpoints of either load with
        the width they were trained with; architecture 3's second channel adds about 5 % and the NODE
        grows with it."""
        probe = cls(spec, norm, preset, width=1, robot_encoder=robot_encoder, task_conditioned=task_conditioned)
        base = parameter_count(probe)  # everything but the width-dependent part (~ w^2 + w (L + m + 2 + 1 + L + 1))
        m = PRESETS[preset]["modes"]
        lat = 2 * m
        inputs = lat + m + 2 + (TASK_SIZE if task_conditioned else 0)

        # params(w) = base - params(1) + [inputs w + w + w^2 + w + w lat + lat] - [same at w = 1]
        def extra(w):
            return inputs * w + w + w * w + w + w * lat + lat

        return min(range(1, 4096), key=lambda w: abs(base - extra(1) + extra(w) - target))

    def _f(self, z, r, tau, task=None):
        q = source_drive(tau, self.ramp_periods)
        ramp = (tau / self.ramp_periods).clamp(0, 1)
        if task is not None:  # a task-conditioned NODE: the normalized task among the inputs
            return self.dynamics(torch.cat([z, r, q[:, None], ramp[:, None], task], dim=-1)) * (2 * math.pi)
        return self.dynamics(torch.cat([z, r, q[:, None], ramp[:, None]], dim=-1)) * (2 * math.pi)

    def forward(self, images, states, actions, t0, cold=None, task=None):
        if self.task_conditioned:
            task = self.checked_task(task, actions.shape[0]).to(actions.dtype)
        elif task is not None:
            raise ValueError(f"this {self.name} is not task-conditioned: it takes no task (predict ignores one)")
        b, h = actions.shape[0], actions.shape[1]
        cold = (t0 <= 0) if cold is None else cold  # at t = 0 there is no field yet: start at rest
        if bool(cold.all()):  # every sample starts at rest: no need to encode the observation
            z = self.readout.weight.new_zeros(b, self.latent)
        else:
            z = self.wave(images / self.norm.image)["z0"].expand(b, -1)  # one image may serve every sample
            if cold.any():  # a cold start: the latent state at rest
                z = z * (~cold).to(z.dtype)[:, None]
        if self.task_conditioned:  # the task's source in the robot encoder, the task in the dynamics
            r_all = self.robot(self.normalized_state(states), task[:, None, :2])
            task = self.normalized_task(task)
        else:
            r_all = self.robot(self.normalized_state(states))  # (B, h + 1, m)
        tau0 = t0 * (self.periods_per_action / (self.steps_per_action * self.spec["dt"]))
        k = self.latent_steps
        dt = self.periods_per_action / k
        out = [F.softplus(self.readout(z))]
        for a in range(h):
            r0, r1 = r_all[:, a], r_all[:, a + 1]
            for j in range(k):
                tau = tau0 + (a * k + j) * dt
                r = r0 + (j / k) * (r1 - r0)
                rm = r0 + ((j + 0.5) / k) * (r1 - r0)
                half = z + 0.5 * dt * self._f(z, r, tau, task)
                z = z + dt * self._f(half, rm, tau + 0.5 * dt, task)
                out.append(F.softplus(self.readout(z)))
        return self.to_output_steps(torch.stack(out, dim=-1), h)

    @torch.no_grad()
    def calibrate(self, batch, burn_in: int) -> None:
        """Data-dependent initialization of the output scale through the readout's biases: set
        ``softplus(b_s) = `` the batch's mean normalized signal ``s`` (the latent state at rest
        reads ``softplus(b)``), and keep ``log_scale`` at 0. Scaling the output instead multiplied
        by up to exp(4.5) an initial readout that sat in softplus's flat tail, and two of three
        training seeds stayed at the targets' variance."""
        target = torch.stack([batch["E_sc"], batch["E_focus"]], dim=1) / self.norm.energy
        k = target.shape[-1] // batch["actions"].shape[1]
        mean = target[..., burn_in * k :].mean(dim=(0, 2)).clamp(min=1e-6).to(self.readout.bias)
        self.readout.bias.copy_(mean + torch.log(-torch.expm1(-mean)))  # softplus^-1
        self.log_scale.zero_()
