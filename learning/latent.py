"""The latent 1D damped wave equation of the AEM and its numerical integration (torch, autograd).

On the latent domain ``Gamma = [0, 1]`` (N interior nodes, ``z = 0`` at both ends), in time
measured in source periods (``tau = f t``), each channel (the total and the incident field) obeys

    z_tt = d_x( c^2(x, tau) d_x z ) - sigma(x) z_t + s(x) q(tau),
    q(tau) = ramp(tau) cos(2 pi tau),

with ``c`` the latent wave speed (set by the robot encoder for the total field, a learned constant
profile for the incident field), ``sigma >= 0`` the learned damping (the trainable PML), ``s`` the
latent source shape and ``q`` the source's known time function (docs/scenarios.md: raised-cosine ramp
over the first periods). Leapfrog in time with the damping taken semi-implicitly (centred), which
is stable for ``c dt / dx <= 1`` and any ``sigma >= 0``:

    v^{n+1/2} = [(1 - sigma dt/2) v^{n-1/2} + dt (L(c^n) z^n + s q^n)] / (1 + sigma dt/2),
    z^{n+1}   = z^n + dt v^{n+1/2},

``L(c) z = (c^2_{i+1/2} (z_{i+1} - z_i) - c^2_{i-1/2} (z_i - z_{i-1})) / dx^2``. The readout (the
operator T of the paper) is the latent scattered energy ``sum_x w(x) (z_tot - z_inc)^2 dx`` with
learned weights ``w >= 0``, one per signal (E_sc, E_focus): the same definition as the physical
signals (scattered = total - incident), evaluated at every step.

No network runs inside the time loop; gradients come from autograd through the loop (tested
against finite differences in the tests).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

__all__ = [
    "sine_basis",
    "face_basis",
    "cosine_basis",
    "pml_profile",
    "interior_mask",
    "propagation_cutoff",
    "source_drive",
    "integrate_latent_wave",
    "max_stable_speed",
    "resampling_matrix",
]


def sine_basis(n_nodes: int, n_modes: int, dtype=torch.float32) -> torch.Tensor:
    """(n_modes, n_nodes) sine modes ``sin(m pi x)`` at the interior nodes ``x_i = i / (N + 1)``."""
    x = torch.arange(1, n_nodes + 1, dtype=torch.float64) / (n_nodes + 1)
    m = torch.arange(1, n_modes + 1, dtype=torch.float64)
    return torch.sin(math.pi * m[:, None] * x[None]).to(dtype)


def face_basis(n_nodes: int, n_modes: int, dtype=torch.float32) -> torch.Tensor:
    """(n_modes, n_nodes + 1) cosine modes ``cos((m - 1) pi x)`` at the faces ``x = (i + 1/2) / (N + 1)``
    (a smooth basis for coefficients that need not vanish at the ends, like the wave speed)."""
    x = (torch.arange(0, n_nodes + 1, dtype=torch.float64) + 0.5) / (n_nodes + 1)
    m = torch.arange(0, n_modes, dtype=torch.float64)
    return torch.cos(math.pi * m[:, None] * x[None]).to(dtype)


def cosine_basis(n_nodes: int, n_modes: int, dtype=torch.float32) -> torch.Tensor:
    """(n_modes, n_nodes) cosine modes ``cos((m - 1) pi x)`` at the interior nodes (nonzero at the ends)."""
    x = torch.arange(1, n_nodes + 1, dtype=torch.float64) / (n_nodes + 1)
    m = torch.arange(0, n_modes, dtype=torch.float64)
    return torch.cos(math.pi * m[:, None] * x[None]).to(dtype)


def pml_profile(n_nodes: int, fraction: float, speed: float, reflection: float, dtype=torch.float32) -> torch.Tensor:
    """(n_nodes,) cubic damping layers over ``fraction`` of Gamma at each end (per period).

    For ``z_tt + sigma z_t = c^2 z_xx`` a wave's amplitude decays as ``exp(-int sigma / (2 c) dx)``
    (the damped wave equation's WKB limit for ``sigma << omega``), so a layer of thickness ``L``
    backed by the wall ``z = 0`` returns ``R = exp(-int_0^L sigma dx / c)`` of the amplitude after the
    round trip. With ``sigma = sigma_max (depth / L)^3`` the integral is ``sigma_max L / 4``:

        sigma_max = 4 c ln(1/R) / L,

    the graded-layer design rule (Berenger 1994; Johnson, *Notes on Perfectly Matched Layers*, 2010,
    Sec. 7) written for this equation, whose damping term carries no factor 2 (a first-order PML
    ``u_t + sigma u = ...`` decays as ``sigma / c``). The reflection at speeds other than ``speed``
    is ``R ** (speed / c)``; the lattice adds its own (tested in the tests against this design)."""
    x = torch.arange(1, n_nodes + 1, dtype=torch.float64) / (n_nodes + 1)
    depth = torch.clamp(torch.maximum(fraction - x, x - (1 - fraction)), min=0) / fraction
    sigma_max = 4 * speed * math.log(1 / reflection) / fraction
    return (sigma_max * depth**3).to(dtype)


def interior_mask(n_nodes: int, fraction: float, dtype=torch.float32) -> torch.Tensor:
    """(n_nodes,) 1 at the nodes outside the absorbing layers of :func:`pml_profile`, 0 inside."""
    x = torch.arange(1, n_nodes + 1, dtype=torch.float64) / (n_nodes + 1)
    return ((x >= fraction) & (x <= 1 - fraction)).to(dtype)


def propagation_cutoff(n_nodes: int, steps_per_period: float) -> float:
    """Slowest latent speed (domain lengths per period) at which the source frequency propagates.

    The leapfrog lattice's dispersion relation ``sin(omega dt / 2) = (c dt / dx) sin(k dx / 2)``
    (Taflove & Hagness, *Computational Electrodynamics*, Sec. 2.6) has a real wavenumber only for
    ``c >= (dx / dt) sin(omega dt / 2)``; at ``omega = 2 pi`` per period and ``dt = 1 / steps``
    slower media are evanescent barriers of the lattice, not of the physics."""
    dx, dt = 1.0 / (n_nodes + 1), 1.0 / steps_per_period
    return dx / dt * math.sin(math.pi * dt)


def max_stable_speed(n_nodes: int, steps_per_period: float, safety: float = 0.9) -> float:
    """Largest latent speed (domain lengths per period) with ``c dt / dx <= safety``."""
    return safety * (1.0 / (n_nodes + 1)) * steps_per_period


def source_drive(tau: torch.Tensor, ramp_periods: float) -> torch.Tensor:
    """``q(tau) = ramp(tau) cos(2 pi tau)`` with the raised-cosine ramp over ``ramp_periods``."""
    ramp = torch.where(
        tau < ramp_periods, 0.5 * (1 - torch.cos(math.pi * tau.clamp(min=0) / ramp_periods)), torch.ones_like(tau)
    )
    return torch.where(tau > 0, ramp, torch.zeros_like(tau)) * torch.cos(2 * math.pi * tau)


def resampling_matrix(n_actions: int, latent_steps: int, output_steps: int, dtype=torch.float32) -> torch.Tensor:
    """(n_actions L + 1, n_actions K) linear interpolation from the latent samples at
    ``tau = i / L`` (i = 0..hL) to the output steps at ``tau = (j + 1) / K`` (per action)."""
    src = torch.arange(n_actions * latent_steps + 1, dtype=torch.float64) / latent_steps
    dst = torch.arange(1, n_actions * output_steps + 1, dtype=torch.float64) / output_steps
    pos = (dst * latent_steps).clamp(max=n_actions * latent_steps - 1e-9)
    lo = pos.floor().long()
    frac = pos - lo
    w = torch.zeros(len(src), len(dst), dtype=torch.float64)
    w[lo, torch.arange(len(dst))] = 1 - frac
    w[lo + 1, torch.arange(len(dst))] = frac
    return w.to(dtype)


def integrate_latent_wave(
    z0,
    v0,
    c2_faces,
    sigma,
    source,
    weights,
    tau0,
    steps_per_action: int,
    n_actions: int,
    ramp_periods: float,
    periods_per_action: float = 1.0,
):
    """Integrate the latent equation over ``n_actions`` actions and read out the signals.

    Args:
        z0, v0: (B, C, N) initial displacement and velocity (channel 0 total, 1 incident; with a
            single channel the readout is that channel's own ``sum w z^2 dx``).
        c2_faces: (B, C, n_actions + 1, N + 1) squared speeds at the faces at each action boundary;
            linearly interpolated in time within an action (the robot moves linearly, d' = a).
        sigma: (B, C, N) damping >= 0; source: (B, C, N) source shape.
        weights: (S, N) readout weights >= 0, one row per output signal, or (K, S, N) for ``C = 2 K``
            channels in (total, incident) pairs: the signal is the sum of the pairs' readouts; or
            (B, K, S, N), a readout per sample (a task-conditioned model's, set by the task's region).
        tau0: (B,) start time of the window in periods.
        steps_per_action: latent time steps per action (the latent ``dt`` is independent of the FDTD's).

    Returns:
        (B, S, n_actions * steps_per_action + 1) signals at ``tau0 + i dt`` (the first from the initial
        condition), and the final (z, v).
    """
    n = z0.shape[-1]
    dx = 1.0 / (n + 1)
    steps = n_actions * steps_per_action
    dt = periods_per_action / steps_per_action
    if weights.dim() == 3 and z0.shape[1] != 2 * weights.shape[0]:
        raise ValueError(
            f"{weights.shape[0]} readout channels need {2 * weights.shape[0]} latent channels; got {z0.shape[1]}"
        )
    if weights.dim() == 4 and (z0.shape[1] != 2 * weights.shape[1] or weights.shape[0] != z0.shape[0]):
        raise ValueError(
            f"per-sample readouts (B, K, S, N) of shape {tuple(weights.shape)} need {2 * weights.shape[1]} latent "
            f"channels and {weights.shape[0]} samples; got {tuple(z0.shape[:2])}"
        )
    damp_m = 1 - 0.5 * dt * sigma
    damp_p = 1 / (1 + 0.5 * dt * sigma)
    # what does not depend on the state: the speeds at the action boundaries and their changes, the drive
    frac = torch.arange(steps_per_action, dtype=z0.dtype, device=z0.device) / steps_per_action
    c_lo = c2_faces[:, :, :-1].permute(2, 0, 1, 3).contiguous()  # (h, B, C, N + 1)
    c_step = c2_faces[:, :, 1:].permute(2, 0, 1, 3) - c_lo
    tau = tau0[:, None] + dt * torch.arange(steps, dtype=z0.dtype, device=z0.device)
    drive = source_drive(tau, ramp_periods).T.contiguous()[:, :, None, None]  # (steps, B, 1, 1)
    push = (dt * damp_p) * source  # the forcing of step i is push * drive[i]
    damp_m = damp_m * damp_p
    step_v = dt * damp_p
    scale = dx * dx
    # per step, in this order of operations in both loops: c2 = (c_lo + frac dc) / dx^2 (linear in time
    # within an action), v <- damp_m v + step_v lap + push drive_i, z <- z + dt v
    if torch.is_grad_enabled():
        z, v = z0, v0
        zs = [z]
        for i in range(steps):
            a, f = divmod(i, steps_per_action)
            zp = F.pad(z, (1, 1))
            flux = ((c_lo[a] + frac[f] * c_step[a]) / scale) * (zp[..., 1:] - zp[..., :-1])
            v = damp_m * v + step_v * (flux[..., 1:] - flux[..., :-1]) + push * drive[i]
            z = z + dt * v
            zs.append(z)
        zt = torch.stack(zs)
    else:  # planning: the same arithmetic in place, in buffers allocated once (a fresh tensor per
        # operation made each one ~3x slower at 257 candidates x 4 channels x 64 nodes, measured)
        zt = torch.zeros((steps + 1, *z0.shape[:-1], n + 2), dtype=z0.dtype, device=z0.device)  # padded
        zt[0, ..., 1:-1] = z0
        v = v0.clone()
        c2, flux = torch.empty_like(c_lo[0]), torch.empty_like(c_lo[0])
        lap, tmp = torch.empty_like(v), torch.empty_like(v)
        for i in range(steps):
            a, f = divmod(i, steps_per_action)
            torch.mul(c_step[a], frac[f], out=c2)
            c2.add_(c_lo[a]).div_(scale)
            torch.sub(zt[i, ..., 1:], zt[i, ..., :-1], out=flux)
            flux.mul_(c2)
            torch.sub(flux[..., 1:], flux[..., :-1], out=lap)
            v.mul_(damp_m).add_(lap.mul_(step_v)).add_(torch.mul(push, drive[i], out=tmp))
            torch.add(zt[i, ..., 1:-1], torch.mul(v, dt, out=tmp), out=zt[i + 1, ..., 1:-1])
        zt = zt[..., 1:-1]
        z = zt[-1]
    if weights.dim() == 4:  # a readout per sample
        scattered = zt[:, :, 0::2] - zt[:, :, 1::2]  # (T, B, K, N)
        return torch.einsum("tbkn,bksn->bst", scattered * scattered, weights * dx), (z, v)
    if weights.dim() == 2:
        scattered = zt[:, :, 0] - zt[:, :, 1] if z0.shape[1] > 1 else zt[:, :, 0]
        signals = torch.einsum("tbn,sn->bst", scattered * scattered, weights * dx)
    else:
        scattered = zt[:, :, 0::2] - zt[:, :, 1::2]  # (T, B, K, N)
        signals = torch.einsum("tbkn,ksn->bst", scattered * scattered, weights * dx)
    return signals, (z, v)
