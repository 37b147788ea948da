"""The AEM's latent domain as a wave-physics object: its absorbing layers reflect what they are
designed to, its readout ignores them, its speeds propagate the source frequency, its encoded
state starts at the output's scale; and the sensor images resolve the wave."""

import math

import numpy as np
import pytest
import torch

from learning import latent
from learning.aem import ARCHITECTURES, PML_DESIGN_SPEED, PML_FRACTION
from learning.checkpoints import build_model
from learning.model import LATEST_ARCHITECTURE, Normalization

SPEC = dict(config="P1", frames=3, image_size=16, steps_per_action=25, state_size=2, dt=4e-5)
NORM = Normalization(image=1.0, energy=1.0, state_lo=np.full(2, -8.0), state_hi=np.full(2, 8.0), rate=250.0)


def _history(z, v, c2, sigma, steps, dt):
    """Displacements (steps, N) of the latent leapfrog, one step at a time (the model's integrator)."""
    b, ch, n = z.shape
    c2f = c2.expand(b, ch, 2, n + 1)
    zero = torch.zeros(b, ch, n, dtype=z.dtype)
    w = torch.zeros(1, n, dtype=z.dtype)
    out = []
    for _ in range(steps):
        _, (z, v) = latent.integrate_latent_wave(
            z, v, c2f, sigma, zero, w, torch.zeros(b, dtype=z.dtype), 1, 1, 4.0, dt
        )
        out.append(z[0, 0].clone())
    return torch.stack(out)


def _reflection(n, steps_per_period, sigma, speed):
    """Amplitude reflected into the interior by the right-hand layer of ``sigma`` (backed by the wall
    z = 0) for a right-going wave packet at the source frequency and latent ``speed`` (domain lengths
    per period): the difference from the same packet on a five times longer lattice (same spacing,
    same left layer, no right layer within reach), over the packet's incident amplitude."""
    dt = 1.0 / steps_per_period
    dx = 1.0 / (n + 1)
    big = 5 * n + 4
    x = torch.arange(1, big + 1, dtype=torch.float64) * dx
    k = 2 * math.pi / speed
    z0 = torch.exp(-(((x - 0.4) / 0.12) ** 2)) * torch.cos(k * (x - 0.4))
    dz = torch.gradient(z0, spacing=dx)[0]
    v0 = -speed * dz  # right-going: z(x - c t)
    steps = int(1.4 / speed / dt)
    small = _history(
        z0[:n].view(1, 1, n),
        v0[:n].view(1, 1, n),
        torch.full((1, 1, 1, n + 1), speed**2, dtype=torch.float64),
        sigma.view(1, 1, n),
        steps,
        dt,
    )
    ref_sigma = torch.zeros(big, dtype=torch.float64)
    ref_sigma[: n // 2] = sigma[: n // 2]
    # the longer lattice is integrated on [0, 1] with spacing 1/(big + 1): the same lattice if the
    # speed is scaled by the ratio of spacings (the operator is c^2 / dx^2)
    scale = (1.0 / (big + 1)) / dx
    long = _history(
        z0.view(1, 1, big),
        v0.view(1, 1, big),
        torch.full((1, 1, 1, big + 1), (speed * scale) ** 2, dtype=torch.float64),
        ref_sigma.view(1, 1, big),
        steps,
        dt,
    )[:, :n]
    interior = slice(int(PML_FRACTION * (n + 1)), int((1 - PML_FRACTION) * (n + 1)))
    return float((small - long)[:, interior].abs().max() / long[:, interior].abs().max())


def test_the_latent_layer_reflects_what_it_is_designed_to():
    """Architecture 2's layer (64 nodes, 8 steps per period, cubic grading over 15 % of Gamma,
    design reflection 1e-2 at 0.75 of the CFL limit) returns its design amplitude within a factor of
    2, and ``R ** (c_design / c)`` at 0.9 of the limit within the same factor. The rule of architecture 1,
    written for a first-order PML, designed 1e-3 on 32 nodes and returns over 10x that."""
    arch = ARCHITECTURES[2]
    n, steps = arch["nodes"], 8
    c_max = latent.max_stable_speed(n, steps)
    design = PML_DESIGN_SPEED * c_max
    sigma = latent.pml_profile(n, PML_FRACTION, design, arch["reflection"], torch.float64)
    for share in (0.75, 0.9):
        expected = arch["reflection"] ** (PML_DESIGN_SPEED / share)
        measured = _reflection(n, steps, sigma, share * c_max)
        assert expected / 2 <= measured <= 2 * expected, (share, measured, expected)
    # slower waves see a thicker layer in wavelengths: below the WKB value (1.3e-3 against 3.2e-3 at 0.6)
    assert _reflection(n, steps, sigma, 0.6 * c_max) <= arch["reflection"] ** (PML_DESIGN_SPEED / 0.6)
    # the old rule: sigma_max = 4 c ln(1/R) / (2 L), half the damping, on 32 nodes
    old = 0.5 * latent.pml_profile(32, PML_FRACTION, 0.6 * latent.max_stable_speed(32, steps), 1e-3, torch.float64)
    assert _reflection(32, steps, old, 0.6 * latent.max_stable_speed(32, steps)) > 10 * 1e-3


def _aem(architecture=LATEST_ARCHITECTURE):
    torch.manual_seed(0)
    return build_model("aem", SPEC, NORM, robot_encoder="mlp", architecture=architecture)


def test_readout_weights_vanish_in_the_layers_and_speeds_stay_above_the_cutoff():
    """The physical energies exclude the PML, so the latent readout must; and no encoded speed may
    fall below the lattice's propagation cut-off at the source frequency (a barrier of the grid)."""
    net = _aem()
    n = net.size["nodes"]
    layer = latent.interior_mask(n, PML_FRACTION) == 0
    assert layer.sum() >= 2 * int(PML_FRACTION * n) - 1
    with torch.no_grad():
        net.readout.normal_(0, 3.0)
        w = torch.nn.functional.softplus(net.readout @ net.basis + net.readout_bias[:, None]) * net.readout_mask
    assert float(w[..., layer].abs().max()) == 0.0 and float(w[..., ~layer].min()) > 0  # every channel
    steps_per_period = net.latent_steps / net.periods_per_action
    cutoff = latent.propagation_cutoff(n, steps_per_period)
    assert math.isclose(cutoff / net.c_max, math.sin(math.pi / 8) / 0.9, rel_tol=1e-9)  # 0.425 at 8 steps
    extremes = torch.tensor([-1e3, 0.0, 1e3])
    speeds = net._speed2(extremes).sqrt()
    assert float(speeds.min()) >= 1.1 * cutoff * (1 - 1e-6) and float(speeds.max()) <= net.c_max * (1 + 1e-6)


def test_architecture_1_is_kept_for_its_checkpoints():
    """Checkpoints written before architectures were recorded load as they were trained."""
    old = _aem(1)
    assert old.size["nodes"] == 32 and old.c_min == 0.2 and float(old.readout_mask.min()) == 1.0


def _warm_batch(b=8, h=6):
    g = torch.Generator().manual_seed(1)
    k = SPEC["steps_per_action"]
    return dict(
        images=torch.randn(b, 3, 16, 16, generator=g),
        states=torch.rand(b, h + 1, 2, generator=g) * 4 - 2,
        actions=torch.zeros(b, h, 2),
        t0=torch.full((b,), 0.03),
        E_sc=torch.rand(b, h * k, generator=g) + 0.5,
        E_focus=torch.rand(b, h * k, generator=g) * 0.2 + 0.1,
    )


@pytest.mark.parametrize(
    "architecture, warmup, bound",
    [
        (2, 0, 10),
        pytest.param(
            3,
            0,
            10,
            marks=pytest.mark.xfail(
                strict=True,
                reason="open: without a warm-up Adam's first step takes this warm window from 0.21 to 8.3 (39x)",
            ),
        ),
        (3, 50, 2),
    ],
)
def test_the_encoded_state_starts_at_the_output_scale_and_adam_does_not_blow_it_up(architecture, warmup, bound):
    """After calibration (log_scale ~ 13 on the shipped data, a factor 4e5) the encoded initial
    condition entered in latent units and Adam's first steps took the warm-window MSE from 0.21 to
    382. In output units, an O(1) encoder output is an O(1) normalized energy whatever the scale,
    and the training's first six steps keep a warm window's loss within 10x of its start
    (architecture 2, 4x after the first step). Architecture 3 does so only with the learning rate's
    warm-up (within 2x); without it (the default: the warm-up did not lower the validation MSE)
    Adam's first step, a sign step of the full rate, takes it to 39x: strict xfail, so a fix shows."""
    from learning.training import TrainConfig, _loss, optimizer

    batch = _warm_batch()
    net = _aem(architecture)
    net.calibrate(batch, burn_in=2)  # as training does: the scale of the source-driven response
    assert float(net.log_scale.detach().min()) > 3  # the latent energies are far from the output's unit
    opt, sched = optimizer(TrainConfig(epochs=10, steps_per_epoch=100, warmup=warmup), net)
    losses = []
    for _ in range(6):
        loss = _loss(net, batch, "cpu", NORM)
        losses.append(float(loss.detach()))
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        sched.step()
    assert losses[0] < 10 and max(losses) < bound * losses[0], losses


def test_node_calibration_sets_its_readout_to_the_data_mean():
    """NODE's state at rest reads softplus(b): calibration puts b where that equals the batch's mean
    signals (scaling the output instead left two of three training seeds at the targets' variance)."""
    torch.manual_seed(0)
    net = build_model("node", SPEC, NORM, robot_encoder="mlp")
    batch = _warm_batch()
    net.calibrate(batch, burn_in=2)
    k = SPEC["steps_per_action"]
    want = torch.stack([batch["E_sc"][:, 2 * k :].mean(), batch["E_focus"][:, 2 * k :].mean()])
    got = torch.nn.functional.softplus(net.readout.bias.detach())
    assert torch.allclose(got, want, rtol=1e-5) and float(net.log_scale.abs().max()) == 0.0


def test_one_observation_is_encoded_once_for_every_candidate():
    """Broadcasting one encoded observation over B sequences gives the prediction of B copies."""
    for name in ("aem", "node"):
        torch.manual_seed(0)
        net = build_model(name, SPEC, NORM, robot_encoder="mlp")
        b = _warm_batch(b=4)
        one = net(b["images"][:1], b["states"], b["actions"], b["t0"])
        many = net(b["images"][:1].expand(4, -1, -1, -1), b["states"], b["actions"], b["t0"])
        assert torch.allclose(one, many, rtol=1e-4, atol=0.0)


@pytest.mark.parametrize("preset", ["quick", "full"])
def test_sensor_images_resolve_the_wave(preset):
    """Pixels per wavelength over Omega (30 m at 1.531 m): at least 3 in the quick preset and 4 in the
    full one, for the datasets and the table (below 2 the encoder cannot see the wave)."""
    from control.scenarios import WORLD
    from learning.generation import SIZES

    wavelength = WORLD.medium.sound_speed / WORLD.frequency
    need = 3 if preset == "quick" else 4
    size = SIZES[preset]["image_size"]
    assert size * wavelength / (2 * WORLD.half_width) >= need, (preset, size)


def test_the_log_energy_term_weighs_relative_errors():
    """A prediction twice the truth costs (log 2)^2 in the log term whatever the energy's size, while
    the MSE of the same error at 0.05 E_ref is 400 times smaller than at 1 E_ref."""
    from learning.training import LOG_FLOOR, _loss

    class Twice(torch.nn.Module):
        def forward(self, images, states, actions, t0, cold=None):
            return 2 * self.target

    batch = _warm_batch()
    for level in (1.0, 0.05):
        b = dict(batch, E_sc=torch.full_like(batch["E_sc"], level), E_focus=torch.full_like(batch["E_focus"], level))
        m = Twice()
        m.target = torch.stack([b["E_sc"], b["E_focus"]], dim=1)
        mse = float(_loss(m, b, "cpu", NORM))
        both = float(_loss(m, b, "cpu", NORM, log_weight=1.0))
        assert math.isclose(mse, level**2, rel_tol=1e-6)
        expected = math.log((2 * level + LOG_FLOOR) / (level + LOG_FLOOR)) ** 2
        assert math.isclose(both - mse, expected, rel_tol=1e-5)


def test_the_layer_ablations_remove_what_they_name():
    """``aem_nolayers`` keeps the learned damping and drops only the layers' term; ``aem_nopml``
    drops all damping; both with the AEM's weights otherwise (the ablations of the paper's Fig. 3)."""
    full = _aem()
    with torch.no_grad():
        full.damping_profile.normal_(0, 1.0)
    state = full.state_dict()
    bare = build_model("aem_nolayers", SPEC, NORM, robot_encoder="mlp")
    bare.load_state_dict(state)
    none = build_model("aem_nopml", SPEC, NORM, robot_encoder="mlp")
    none.load_state_dict({k: v for k, v in state.items() if k in none.state_dict()})
    layers = torch.nn.functional.softplus(full.pml_gain) * full.pml_profile
    assert torch.allclose(full.sigma() - bare.sigma(), layers, rtol=0, atol=1e-6)
    interior = full.pml_profile == 0
    assert interior.any() and torch.equal(full.sigma()[interior], bare.sigma()[interior])
    assert float(bare.sigma().min()) > 0 and float(none.sigma().abs().max()) == 0.0
    b = _warm_batch()
    with torch.no_grad():
        outs = [m(b["images"], b["states"], b["actions"], b["t0"]) for m in (full, bare, none)]
    assert not torch.allclose(outs[0], outs[1]) and not torch.allclose(outs[1], outs[2])


def test_latent_channels_are_independent_strings_whose_signals_add():
    """Two (total, incident) pairs integrated together read out the sum of each pair integrated
    alone: the channels share the damping and nothing else."""
    g = torch.Generator().manual_seed(3)
    b, n, h, steps = 3, 24, 2, 8
    z, v = (
        torch.randn(b, 4, n, generator=g, dtype=torch.float64),
        torch.randn(b, 4, n, generator=g, dtype=torch.float64),
    )
    c2 = 0.2 + 0.5 * torch.rand(b, 4, h + 1, n + 1, generator=g, dtype=torch.float64)
    sigma = torch.rand(b, 4, n, generator=g, dtype=torch.float64).abs()
    sigma[:, 2:] = sigma[:, :2]  # shared
    source = torch.randn(b, 4, n, generator=g, dtype=torch.float64)
    w = torch.rand(2, 2, n, generator=g, dtype=torch.float64)
    tau0 = torch.zeros(b, dtype=torch.float64)
    both, _ = latent.integrate_latent_wave(z, v, c2, sigma, source, w, tau0, steps, h, 4.0)
    parts = [
        latent.integrate_latent_wave(z[:, s], v[:, s], c2[:, s], sigma[:, s], source[:, s], w[i], tau0, steps, h, 4.0)[
            0
        ]
        for i, s in enumerate((slice(0, 2), slice(2, 4)))
    ]
    torch.testing.assert_close(both, parts[0] + parts[1], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="2 readout channels need 4 latent channels; got 2"):
        latent.integrate_latent_wave(z[:, :2], v[:, :2], c2[:, :2], sigma[:, :2], source[:, :2], w, tau0, steps, h, 4.0)


@pytest.mark.parametrize("dtype, channels", [(torch.float32, 4), (torch.float64, 2), (torch.float32, 1)])
def test_the_planning_loop_is_the_training_loop(dtype, channels):
    """Without autograd (the planner's candidates) the latent equation runs in place in buffers
    allocated once; it performs the training loop's operations in the same order, so the signals
    and the final state are the same to the last bit (one, two and four channels)."""
    g = torch.Generator().manual_seed(5)
    b, n, h, steps = 5, 20, 3, 8

    def rand(*shape):
        return torch.rand(*shape, generator=g, dtype=torch.float64).to(dtype)

    z, v = rand(b, channels, n) - 0.5, rand(b, channels, n) - 0.5
    c2 = 0.02 + 0.08 * rand(b, channels, h + 1, n + 1)  # c dt / dx <= 0.84: stable
    sigma, source = rand(b, channels, n), rand(b, channels, n) - 0.5
    w = rand(channels // 2, 2, n) if channels > 2 else rand(2, n)
    tau0 = 3.0 * rand(b)
    args = (z, v, c2, sigma, source, w, tau0, steps, h, 2.0)
    trained, (z_t, v_t) = latent.integrate_latent_wave(*args)
    with torch.no_grad():
        planned, (z_p, v_p) = latent.integrate_latent_wave(*args)
    assert trained.shape == (b, 2, h * steps + 1) and torch.isfinite(trained).all()
    assert torch.equal(planned, trained) and torch.equal(z_p, z_t) and torch.equal(v_p, v_t)


def test_architecture_3_has_two_channels_that_both_learn():
    """Architecture 3: two latent channels, about 6 % more parameters than architecture 2, a finite
    warm and cold prediction, and a gradient reaching both channels' readout and source."""
    from learning.model import parameter_count

    two, three = _aem(2), _aem(3)
    assert three.channels == 2 and three.readout.shape == (2, 2, three.size["modes"])
    assert 1.0 < parameter_count(three) / parameter_count(two) < 1.1
    b = _warm_batch()
    with torch.no_grad():
        three.readout.normal_(0, 0.5)
    pred = three(b["images"], b["states"], b["actions"], b["t0"])
    cold = three(b["images"], b["states"], b["actions"], b["t0"], torch.ones(len(b["t0"]), dtype=torch.bool))
    assert torch.isfinite(pred).all() and torch.isfinite(cold).all() and (pred >= 0).all()
    pred.sum().backward()
    for name in ("readout", "source", "background"):
        grad = getattr(three, name).grad.view(2, -1)
        assert (grad.abs().sum(dim=1) > 0).all(), name
