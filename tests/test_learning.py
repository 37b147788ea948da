"""learning: the latent integrator (conservation, dispersion, gradients), the models, the HDF5
datasets (resume, checks, lazy windows) and training (checkpoints, resume, bad input)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from learning import latent
from learning.aem import AEM
from learning.checkpoints import build_model, load_model
from learning.datasets import dataset_files, read_episode
from learning.generation import generate_dataset
from learning.model import Normalization, parameter_count
from learning.training import train
from learning.windows import WindowDataset


# -- the latent wave equation -----------------------------------------------------------------------
def _run(z0, v0, c2, sigma, source, steps, n_actions=1, weights=None, dtype=torch.float64):
    b, c, n = z0.shape
    w = torch.ones(1, n, dtype=dtype) if weights is None else weights
    c2f = c2[:, :, None, :].expand(b, c, n_actions + 1, n + 1) if c2.ndim == 3 else c2
    return latent.integrate_latent_wave(
        z0, v0, c2f, sigma, source, w, torch.zeros(b, dtype=dtype), steps, n_actions, 4.0
    )


def test_standing_mode_oscillates_at_its_discrete_frequency():
    """Mode sin(m pi x) with constant c: z(t) = cos(w t) with the leapfrog dispersion relation
    sin(w dt / 2) = (c dt / dx) sin(m pi dx / 2)."""
    n, steps, m = 63, 40, 3
    dx, dt = 1.0 / (n + 1), 1.0 / 40
    c = 0.5 * dx / dt
    x = torch.arange(1, n + 1, dtype=torch.float64) * dx
    z0 = torch.sin(m * math.pi * x)[None, None]
    w = 2 / dt * math.asin(c * dt / dx * math.sin(m * math.pi * dx / 2))
    # at rest at t = 0: v^{-1/2} = -v^{+1/2} = -(dt/2) L z0, L z0 = lam z0 for a mode
    lam = -(4 / dx**2) * math.sin(m * math.pi * dx / 2) ** 2 * c**2
    v0 = -0.5 * dt * lam * z0
    zero = torch.zeros_like(z0)
    _, (z, _) = _run(z0, v0, torch.full((1, 1, n + 1), c * c, dtype=torch.float64), zero, zero, steps, n_actions=25)
    t = 25 * steps * dt
    amp = float((z * z0).sum() / (z0 * z0).sum())
    assert amp == pytest.approx(math.cos(w * t), abs=2e-3)


def test_energy_conserved_without_damping_and_decays_with_it():
    n, steps = 64, 200
    dx, dt = 1.0 / (n + 1), 1.0 / steps
    x = torch.arange(1, n + 1, dtype=torch.float64) * dx
    z0 = torch.exp(-(((x - 0.4) / 0.05) ** 2))[None, None]
    c2 = (torch.linspace(0.2, 0.5, n + 1, dtype=torch.float64) * 0.9 * dx / dt) ** 2
    c2 = c2[None, None]
    zero = torch.zeros_like(z0)

    def energy(z, v):
        g = torch.diff(
            torch.cat([torch.zeros(1, 1, 1, dtype=z.dtype), z, torch.zeros(1, 1, 1, dtype=z.dtype)], -1), dim=-1
        )
        return float(0.5 * (v * v).sum() * dx + 0.5 * (c2 * g * g).sum() / dx)

    e0 = energy(z0, zero)
    _, (z, v) = _run(z0, zero, c2, zero, zero, steps, n_actions=20)
    assert energy(z, v) == pytest.approx(e0, rel=2e-2)  # staggered v: O(dt) offset, no drift
    _, (z, v) = _run(z0, zero, c2, torch.full_like(z0, 2.0), zero, steps, n_actions=20)
    assert energy(z, v) < 0.01 * e0


def test_gradients_match_finite_differences():
    torch.manual_seed(0)
    n, k, h = 16, 12, 3
    dx, dt = 1.0 / (n + 1), 1.0 / k
    cmax = 0.8 * dx / dt
    z0 = 0.1 * torch.randn(2, 2, n, dtype=torch.float64)
    v0 = 0.1 * torch.randn(2, 2, n, dtype=torch.float64)
    c2 = (cmax * (0.5 + 0.4 * torch.rand(2, 2, h + 1, n + 1, dtype=torch.float64))) ** 2
    sigma = torch.rand(2, 2, n, dtype=torch.float64)
    source = torch.randn(2, 2, n, dtype=torch.float64)
    w = torch.rand(2, n, dtype=torch.float64)
    inputs = [z0, v0, c2, sigma, source]
    for t in inputs:
        t.requires_grad_(True)

    def f(*args):
        return latent.integrate_latent_wave(*args, w, torch.zeros(2, dtype=torch.float64), k, h, 2.0)[0].sum()

    assert torch.autograd.gradcheck(f, inputs, eps=1e-6, atol=1e-6, rtol=1e-5)


# -- models ---------------------------------------------------------------------------------------
SPEC = dict(config="R", frames=3, image_size=32, steps_per_action=8, state_size=18, dt=1e-3 / 8)
NORM = Normalization(0.3, 100.0, np.full(18, 0.2), np.full(18, 1.0), 250.0)


def test_parameter_counts():
    """The paper's scale (2.7 M) is that of the one-channel AEM (architecture 2) with a per-cylinder
    robot encoder; the two channels of architecture 3 double the initial-condition head (3.6 M at the
    paper's size); the default pair encoder adds its Deep Sets over pairs (4.2 M); NODE matches each."""
    paper_spec = dict(SPEC, image_size=128)
    for architecture, encoder, size in ((2, "cylinders", 2.7e6), (3, "cylinders", 3.64e6), (3, "pairs", 4.17e6)):
        paper = {
            name: parameter_count(
                build_model(name, paper_spec, NORM, "paper", robot_encoder=encoder, architecture=architecture)
            )
            for name in ("aem", "node")
        }
        assert paper["aem"] == pytest.approx(size, rel=0.1)
        assert paper["node"] == pytest.approx(paper["aem"], rel=0.1)
    cpu = {name: parameter_count(build_model(name, SPEC, NORM, "cpu")) for name in ("aem", "node")}
    assert cpu["node"] == pytest.approx(cpu["aem"], rel=0.1)
    with pytest.raises(ValueError, match="valid models"):
        build_model("lstm", SPEC, NORM)


def test_models_predict_nonnegative_signals_and_aem_scatters_only_through_the_robot():
    torch.manual_seed(0)
    imgs = torch.randn(3, 3, 32, 32)
    states = 0.2 + 0.8 * torch.rand(3, 3, 18)
    actions = torch.zeros(3, 2, 18)
    t0 = torch.tensor([0.0, 0.01, 0.05])
    for name in ("aem", "aem_nopml", "node"):
        out = build_model(name, SPEC, NORM)(imgs, states, actions, t0)
        assert out.shape == (3, 2, 16) and torch.isfinite(out).all() and (out >= 0).all()
    m = AEM(SPEC, NORM)
    with torch.no_grad():
        for p in m.robot.rho[-1].parameters():
            p.zero_()  # no perturbation of the speed by the robot
        m.wave.heads["ic"].weight.zero_()
        m.wave.heads["ic"].bias.zero_()  # equal (zero) initial total and incident fields
    assert float(m(imgs, states, actions, t0).abs().max()) < 1e-12


def test_predict_protocol_in_physical_units():
    m = AEM(SPEC, NORM)
    out = m.predict({"image": np.zeros((3, 32, 32))}, np.full(18, 0.5), np.zeros((5, 4, 18)))
    assert out.shape == (5, 2, 4 * 8)


# -- datasets and training ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data") / "P1"
    generate_dataset(
        "P1", folder, episodes=3, image_size=16, points_per_wavelength=8, actions=6, workers=2, progress=False
    )
    return folder


def test_dataset_layout_and_attributes(tiny):
    shards = dataset_files(tiny)
    assert len(shards) == 2 and not list((tiny / "episodes").iterdir())
    with h5py.File(shards[0], "r") as f:
        assert f.attrs["config"] == "P1" and list(f.attrs["episodes"]) == [0, 2]
        g = f["episode_00000"]
        assert g["images"].shape == (7, 3, 16, 16) and g["E_sc"].shape == (6, 17)
        assert g["images"].compression == "gzip" and g["images"].chunks == g["images"].shape
    ep = read_episode(shards[0], 0)
    d = ep["states"]
    assert np.allclose(d[1:], d[:-1] + 1e-3 * ep["actions"])  # d' = a over each 1 ms interval
    # episode e starts from layout e of the training stream (the dataset's seed picks the family)
    from control.scenarios import get_configuration

    cfg = get_configuration("P1")
    assert json.loads((tiny / "dataset.json").read_text())["stream"] == "train"
    layouts = WindowDataset(tiny, horizon=2).initial_layouts()
    assert np.array_equal(layouts, [cfg.initial_state(e, "train") for e in (0, 2, 1)])  # shard 0: 0, 2; shard 1: 1
    assert cfg.closest_distance([cfg.initial_state(e, "test") for e in range(20)], layouts).min() > 1e-9


def test_dataset_resume_regenerates_only_what_is_missing(tiny):
    before = read_episode(tiny / "shard-001.h5", 1)
    (tiny / "shard-001.h5").unlink()  # as if interrupted before worker 1 finished
    generate_dataset(
        "P1", tiny, episodes=3, image_size=16, points_per_wavelength=8, actions=6, workers=2, progress=False
    )
    after = read_episode(tiny / "shard-001.h5", 1)
    assert all(np.array_equal(before[k], after[k]) for k in before)  # seeded: the same episode again
    with pytest.raises(ValueError, match="describes another dataset"):
        generate_dataset(
            "P1", tiny, episodes=3, image_size=32, points_per_wavelength=8, actions=6, workers=2, progress=False
        )
    for bad in (0, -1, 1.5):  # refused before anything is written: no empty dataset of no shards
        with pytest.raises(ValueError, match=rf"workers must be a positive integer .*; got {bad}"):
            generate_dataset("P1", tiny.parent / "none", episodes=3, workers=bad, progress=False)
    assert not (tiny.parent / "none").exists()
    # another worker count keeps the dataset's two shards (one process runs them) and regenerates
    # the missing one to the same episode
    (tiny / "shard-001.h5").unlink()
    shards = generate_dataset(
        "P1", tiny, episodes=3, image_size=16, points_per_wavelength=8, actions=6, workers=1, progress=False
    )
    assert [s.name for s in shards] == ["shard-000.h5", "shard-001.h5"] and len(dataset_files(tiny)) == 2
    again = read_episode(tiny / "shard-001.h5", 1)
    assert all(np.array_equal(before[k], again[k]) for k in before)
    record = json.loads((tiny / "dataset.json").read_text())
    assert record["workers"] == 2
    # resuming the finished dataset generates nothing and leaves the recorded generation time as it is
    generate_dataset(
        "P1", tiny, episodes=3, image_size=16, points_per_wavelength=8, actions=6, workers=2, progress=False
    )
    assert json.loads((tiny / "dataset.json").read_text())["generation_wall_s"] == record["generation_wall_s"]


def test_dask_scheduler_runs_the_same_code(tiny, tmp_path):
    """With a scheduler address the workers run on a Dask cluster (here an in-process one) and
    produce the same episodes as joblib did."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        generate_dataset(
            "P1",
            tmp_path / "dask",
            episodes=3,
            image_size=16,
            points_per_wavelength=8,
            actions=6,
            workers=2,
            scheduler=c.scheduler_address,
            progress=False,
        )
    a, b = read_episode(tmp_path / "dask" / "shard-000.h5", 2), read_episode(tiny / "shard-000.h5", 2)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_dataset_checks_name_the_file(tiny, tmp_path):
    with pytest.raises(FileNotFoundError, match="not a dataset folder"):
        dataset_files(tmp_path)
    meta = json.loads((tiny / "dataset.json").read_text())
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "dataset.json").write_text(json.dumps(dict(meta, image_size=64)))
    for s in ("shard-000.h5", "shard-001.h5"):
        (bad / s).symlink_to(tiny / s)
    with pytest.raises(ValueError, match="shard-000.h5 does not match"):
        dataset_files(bad)
    (bad / "shard-001.h5").unlink()
    with pytest.raises(FileNotFoundError, match="missing .*shard-001.h5"):
        dataset_files(bad)


def test_windows_match_the_episodes_and_survive_forked_workers(tiny):
    ds = WindowDataset(tiny, horizon=4)
    uncached = WindowDataset(tiny, horizon=4, cache_bytes=0)  # read from the file per window
    assert all(torch.equal(ds[i][k], uncached[i][k]) for i in range(len(ds)) for k in ds[i])
    assert len(ds) == 3 * 3
    item = ds[1]
    ep = read_episode(tiny / "shard-000.h5", 0)
    assert torch.allclose(item["E_sc"], torch.as_tensor(ep["E_sc"][1:5].ravel(), dtype=torch.float32))
    assert item["images"].shape == (3, 16, 16) and item["states"].shape == (5, 2)
    assert float(item["t0"]) == pytest.approx(1e-3, rel=1e-6)
    loader = torch.utils.data.DataLoader(ds, batch_size=3, num_workers=2, multiprocessing_context="fork")
    assert sum(len(b["t0"]) for b in loader) == len(ds)


def test_training_checkpoints_resume_and_refuse_mismatches(tiny, tmp_path, monkeypatch):
    out = tmp_path / "run"
    _, hist = train(tiny, out, "aem", horizon=3, epochs=1, steps_per_epoch=2, batch=2, progress=False)
    assert (out / "last.pt").exists() and (out / "best.pt").exists() and (out / "loss.png").exists()
    _, hist = train(tiny, out, "aem", horizon=3, epochs=2, steps_per_epoch=2, batch=2, resume=True, progress=False)
    assert [h["epoch"] for h in hist] == [1, 2]
    with pytest.raises(ValueError, match="already holds"):
        train(tiny, out, "aem", horizon=3, epochs=1, steps_per_epoch=2, batch=2, progress=False)
    with pytest.raises(ValueError, match="configuration P1, not P2"):
        load_model(out / "last.pt", config="P2")
    with pytest.raises(ValueError, match="holds a aem model"):
        train(tiny, out, "node", horizon=3, epochs=3, steps_per_epoch=2, batch=2, resume=True, progress=False)
    saved = (out / "last.pt").read_bytes()
    import importlib

    tr = importlib.import_module("learning.training")

    monkeypatch.setattr(tr, "_loss", lambda *a: torch.tensor(float("nan"), requires_grad=True))
    with pytest.raises(FloatingPointError, match="non-finite .*prediction overflowed with finite parameters and data"):
        train(tiny, out, "aem", horizon=3, epochs=3, steps_per_epoch=2, batch=2, resume=True, progress=False)
    assert (out / "last.pt").read_bytes() == saved  # the last good checkpoint is kept


@pytest.mark.parametrize("name", ["node", "aem"])
def test_both_models_train_to_a_finite_loss_on_a_tiny_dataset(tiny, tmp_path, name):
    """Windows shorter than the cold-start burn-in (6 actions by default) keep a scored action: a
    batch of mid-episode cold starts only was once 0/0, a NaN blamed on the learning rate."""
    _, hist = train(tiny, tmp_path / name, name, horizon=4, epochs=2, steps_per_epoch=6, batch=4, progress=False)
    assert all(math.isfinite(h["train"]) and math.isfinite(h["val"]) for h in hist)


def test_the_command_line_passes_the_burn_in(tiny, tmp_path):
    """``--burn-in`` reaches the run's configuration (the long-window recipes set it), and a resume on
    other windows is refused."""
    from learning.training import main

    out = tmp_path / "run"
    main(
        ["--data", str(tiny), "--out", str(out), "--model", "aem", "--horizon", "4", "--burn-in", "2"]
        + ["--epochs", "1", "--steps-per-epoch", "2", "--batch", "4", "--device", "cpu"]
    )
    assert json.loads((out / "config.json").read_text())["burn_in"] == 2
    # resuming it on other windows is refused, naming the option that differs
    with pytest.raises(ValueError, match="trained with burn_in 2; this run asks for 3.*--burn-in 2"):
        train(tiny, out, "aem", horizon=4, burn_in=3, epochs=2, steps_per_epoch=2, batch=4, resume=True, progress=False)
    with pytest.raises(ValueError, match="trained with horizon 4; this run asks for 5"):
        train(tiny, out, "aem", horizon=5, burn_in=2, epochs=2, steps_per_epoch=2, batch=4, resume=True, progress=False)


def test_command_line_lists_valid_commands(capsys):
    from learning.__main__ import main

    assert main(["fit"]) == 2
    assert "valid commands are ['generate', 'train', 'sac']" in capsys.readouterr().err


def test_a_checkpoint_from_before_the_source_delay_loads_without_delay(tmp_path):
    """AEM checkpoints written before the learned source delay load with a zero delay."""
    import torch

    from learning.checkpoints import build_model, load_model
    from learning.model import Normalization

    spec = dict(config="P1", frames=3, image_size=16, steps_per_action=25, state_size=2, dt=4e-5)
    norm = Normalization(image=1.0, energy=1.0, state_lo=np.full(2, -8.0), state_hi=np.full(2, 8.0), rate=250.0)
    net = build_model("aem", spec, norm, robot_encoder="mlp", architecture=1)  # the encoder and AEM of those days
    state = {k: v for k, v in net.state_dict().items() if k != "source_delay"}
    torch.save(
        {"model": "aem", "preset": "cpu", "spec": spec, "norm": norm.as_dict(), "state": state}, tmp_path / "old.pt"
    )
    old = load_model(tmp_path / "old.pt", config="P1")
    assert float(old.delay) < 1e-6 and float(net.delay) > 1.0


# -- the robot encoders ---------------------------------------------------------------------------
def _relabel(config, d, perm):
    """The state of the same layout with the cylinders listed in the order ``perm``."""
    from control.scenarios import get_configuration

    cfg = get_configuration(config)
    c, r = cfg.split_state(d)
    return np.concatenate([c[perm].ravel(), r[perm]]) if cfg.actuates == "centers+radii" else c[perm].ravel()


@pytest.mark.parametrize("kind", ["cylinders", "pairs"])
@pytest.mark.parametrize("config", ["P2", "P4", "F2"])
def test_cylinder_set_encoder_is_blind_to_labels_only(config, kind):
    """The same layout listed in another order gives the same code; moving one cylinder does not."""
    from control.scenarios import get_configuration
    from learning.encoders import build_robot_encoder

    cfg = get_configuration(config)
    spec = dict(config=config, state_size=cfg.state_size)
    torch.manual_seed(0)
    enc = build_robot_encoder(kind, spec, 32, 8)
    # a layout whose first two cylinders lie >= 3 m apart in x, so that swapping x moves both far
    d = next(s for s in (cfg.initial_state(i) for i in range(100)) if abs(s[0] - s[2]) >= 3.0)
    perm = np.roll(np.arange(cfg.n_actuated), 1)
    lo, hi = cfg.state_bounds()
    norm = lambda s: torch.tensor(2 * (s - lo) / (hi - lo) - 1, dtype=torch.float32)  # noqa: E731
    same = enc(norm(_relabel(config, d, perm)))
    assert torch.allclose(enc(norm(d)), same, atol=1e-6)
    moved = d.copy()
    moved[0] += 0.5
    assert float((enc(norm(moved)) - enc(norm(d))).abs().max()) > 1e-4
    swapped_x = d.copy()  # x of cylinder 0 with x of cylinder 1: another layout
    swapped_x[[0, 2]] = swapped_x[[2, 0]]
    # for an untrained (nearly linear) phi the swap changes the mean only at second order: far above
    # the float32 rounding (1e-6) that bounds the relabelled code's difference, if not by much more
    assert float((enc(norm(swapped_x)) - enc(norm(d))).abs().max()) > 1e-5
    with pytest.raises(ValueError, match=r"valid robot encoders are \['cylinders', 'mlp', 'pairs'\]"):
        build_robot_encoder("gnn", spec, 32, 8)


def test_pair_encoder_features_are_the_pair_geometry():
    """The relational encoder's pair features for a tandem pair on the source ray: no offset across
    the ray, the offset along it equal to the distance, the gap the distance less both radii, and the
    interaction phase k0 |d|; static cylinders (R) pair with the actuated ones; P1 has no pairs."""
    from control.scenarios import get_configuration
    from learning.encoders import CylinderPairEncoder

    torch.manual_seed(0)
    enc = CylinderPairEncoder("P2", 16, 4)
    cfg = get_configuration("P2")
    lo, hi = cfg.state_bounds()
    d = np.array([-2.0, 0.0, 3.0, 0.0])  # both on the ray y = 0 from the source at (-10, 0)
    state = torch.tensor(2 * (d - lo) / (hi - lo) - 1, dtype=torch.float32)
    centers, radii = enc.metric_layout(state)
    np.testing.assert_allclose(centers.numpy(), d.reshape(2, 2), atol=1e-6)
    np.testing.assert_allclose(radii.numpy(), [1.0, 1.0])
    seen = {}
    enc.psi.register_forward_hook(lambda mod, inp, out: seen.update(g=inp[0].detach()))  # returns None
    enc(state)
    g = seen["g"].numpy()  # (pairs, 8): pair (0, 1) then (1, 0)
    L, k0 = cfg.world.half_width, cfg.world.wavenumber
    np.testing.assert_allclose(g[0, :4], [5 / L, 0, 5 / L, 3 / L], atol=1e-6)
    np.testing.assert_allclose(g[1, :4], [-5 / L, 0, 5 / L, 3 / L], atol=1e-6)
    np.testing.assert_allclose(g[0, 4:6], [np.cos(5 * k0), np.sin(5 * k0)], atol=1e-5)
    assert len(CylinderPairEncoder("P1", 16, 4).pair_i) == 0
    assert CylinderPairEncoder("P1", 16, 4)(torch.zeros(3, 2)).shape == (3, 4)
    ring = CylinderPairEncoder("R", 16, 4)
    assert len(ring.pair_i) == 18 * 18  # each actuated cylinder with the 17 others and the core
    assert ring(torch.zeros(5, 18)).shape == (5, 4)


def test_batched_states_and_cold_starts_in_predict():
    """``predict`` with one robot state per sequence equals the predictions one by one; a cold start
    does not look at the observation."""
    torch.manual_seed(0)
    spec = dict(config="P2", frames=3, image_size=16, steps_per_action=4, state_size=4, dt=2.5e-4)
    norm = Normalization(1.0, 1.0, np.full(4, -8.0), np.full(4, 8.0), 250.0)
    for name in ("aem", "node"):
        m = build_model(name, spec, norm)
        states = np.array([[-4.0, 1.0, 3.0, -2.0], [5.0, 5.0, -5.0, 5.0]])
        acts = np.zeros((2, 3, 4))
        img = np.random.default_rng(0).normal(size=(3, 16, 16))
        both = m.predict(img, states, acts, t0=0.05)
        for i in range(2):
            np.testing.assert_allclose(both[i], m.predict(img, states[i], acts[i], t0=0.05)[0], rtol=1e-5, atol=1e-7)
        cold = m.predict(img, states, acts, t0=0.05, cold=True)
        np.testing.assert_allclose(cold, m.predict(0 * img, states, acts, t0=0.05, cold=True), rtol=1e-6)
        assert np.abs(cold - both).max() > 0  # the warm start used the image
        with pytest.raises(ValueError, match="2 robot states for 3 action sequences"):
            m.predict(img, states, np.zeros((3, 3, 4)), t0=0.05)


def test_a_checkpoint_without_robot_encoder_option_is_an_mlp_and_resume_checks_it(tiny, tmp_path):
    from learning.checkpoints import checkpoint_robot_encoder

    assert checkpoint_robot_encoder({}) == "mlp"
    out = tmp_path / "run"
    train(tiny, out, "aem", horizon=3, epochs=1, steps_per_epoch=1, batch=2, progress=False, robot_encoder="mlp")
    assert checkpoint_robot_encoder(torch.load(out / "last.pt", weights_only=False)) == "mlp"
    assert load_model(out / "best.pt").robot_encoder == "mlp"
    with pytest.raises(ValueError, match="'mlp' robot encoder; this run asks for 'cylinders'"):
        train(
            tiny,
            out,
            "aem",
            horizon=3,
            epochs=2,
            steps_per_epoch=1,
            batch=2,
            progress=False,
            resume=True,
            robot_encoder="cylinders",
        )


def test_training_configuration_is_validated_in_physics_words():
    """Bad options fail before any data is read, naming the option, what arrived and what is valid."""
    from learning.training import TrainConfig

    with pytest.raises(
        ValueError, match=r"unknown model 'nope'; valid models are \['aem', 'aem_nolayers', 'aem_nopml', 'node'\]"
    ):
        TrainConfig(model="nope")
    with pytest.raises(ValueError, match="learning rate must be finite and > 0; got -0.1"):
        TrainConfig(lr=-0.1)
    with pytest.raises(ValueError, match=r"cold_fraction is a share .* in \[0, 1\); got 1.5"):
        TrainConfig(cold_fraction=1.5)
    with pytest.raises(ValueError, match="horizon must be a positive integer; got 0"):
        TrainConfig(horizon=0)
    with pytest.raises(ValueError, match="log_weight must be finite and >= 0"):
        TrainConfig(log_weight=float("nan"))
    with pytest.raises(ValueError, match=r"unknown architecture 4; valid architectures are \[1, 2, 3\]"):
        TrainConfig(architecture=4)
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match=r"warmup is a number of optimizer steps, an integer >= 0"):
            TrainConfig(warmup=bad)
    cfg = TrainConfig(horizon=4, burn_in=6)
    assert cfg.scored_from == 3  # a cold window keeps a scored action
    with pytest.raises(Exception):  # frozen
        cfg.lr = 1.0


def test_the_schedule_is_torchs_cosine_after_a_linear_warm_up_and_resumes_where_it_stopped(tiny, tmp_path):
    """Without a warm-up the rates are those of ``CosineAnnealingLR`` (the schedule of the runs written
    before it, to rounding); with one, step ``s < W`` runs at ``(s + 1) / W`` of that; and a resumed run
    starts at the rate of the step it stopped at, not at the first."""
    import importlib

    from learning.training import TrainConfig, learning_rate_factor, optimizer

    tr = importlib.import_module("learning.training")
    net = torch.nn.Linear(2, 1)
    ref_opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    ref = torch.optim.lr_scheduler.CosineAnnealingLR(ref_opt, T_max=40, eta_min=3e-3 / 20)
    opt, sched = optimizer(TrainConfig(epochs=4, steps_per_epoch=10, warmup=0), net)
    warm, warm_sched = optimizer(TrainConfig(epochs=4, steps_per_epoch=10, warmup=8), torch.nn.Linear(2, 1))
    for step in range(41):  # the runs stop at the last step (torch's cosine would rise again after it)
        want = ref_opt.param_groups[0]["lr"]
        assert math.isclose(opt.param_groups[0]["lr"], want, rel_tol=1e-9), step
        rise = min(1.0, (step + 1) / 8)
        assert math.isclose(warm.param_groups[0]["lr"], rise * want, rel_tol=1e-9), step
        for o, s in ((ref_opt, ref), (opt, sched), (warm, warm_sched)):
            o.step()
            s.step()
    assert math.isclose(learning_rate_factor(60, 40, 8), 1 / 20)  # past the end: the floor
    out = tmp_path / "run"
    opts = dict(horizon=3, steps_per_epoch=2, batch=2, warmup=3, progress=False)
    train(tiny, out, "aem", epochs=1, **opts)
    cfg = TrainConfig(model="aem", epochs=2, **{k: v for k, v in opts.items() if k != "progress"})
    spec = WindowDataset(tiny, horizon=3).spec
    run = tr._resumed(cfg, out / "last.pt", spec)
    assert run.sched.last_epoch == 2
    assert math.isclose(run.opt.param_groups[0]["lr"], 3e-3 * learning_rate_factor(2, 4, 3), rel_tol=1e-12)
    # a checkpoint written before the warm-up holds CosineAnnealingLR's state: it resumes on the same cosine
    ck = torch.load(out / "last.pt", weights_only=False)
    old_opt = torch.optim.Adam(torch.nn.Linear(2, 1).parameters(), lr=3e-3)
    old = torch.optim.lr_scheduler.CosineAnnealingLR(old_opt, T_max=4, eta_min=3e-3 / 20)
    for _ in range(2):
        old_opt.step()
        old.step()
    ck["scheduler"] = old.state_dict()
    torch.save(ck, out / "last.pt")
    run = tr._resumed(TrainConfig(model="aem", epochs=2, horizon=3, steps_per_epoch=2, batch=2), out / "last.pt", spec)
    assert math.isclose(run.opt.param_groups[0]["lr"], old_opt.param_groups[0]["lr"], rel_tol=1e-12)


def test_an_unknown_data_policy_lists_the_valid_ones(tmp_path):
    with pytest.raises(
        ValueError,
        match=r"unknown data policy 'greedy'; valid policies are \['random', 'travel_hold', 'on_policy', 'goal_path', 'descent'\]",
    ):
        generate_dataset("P1", tmp_path / "d", episodes=1, image_size=16, points_per_wavelength=8, policy="greedy")


def test_train_takes_a_config_or_its_fields_not_both(tiny, tmp_path):
    from learning.training import TrainConfig

    cfg = TrainConfig(model="node", horizon=4, epochs=1, steps_per_epoch=2, batch=2)
    with pytest.raises(ValueError, match=r"pass a TrainConfig or its fields \(\['lr'\]\), not both"):
        train(tiny, tmp_path / "x", config=cfg, lr=1e-3, progress=False)
    _, hist = train(tiny, tmp_path / "y", config=cfg, progress=False)
    assert len(hist) == 1 and json.loads((tmp_path / "y" / "config.json").read_text())["model"] == "node"


def test_kept_epochs_load_and_resume_refuses_another_architecture(tiny, tmp_path):
    """``keep_epochs`` leaves one loadable checkpoint per epoch (the rank-selected checkpoint of the
    ablation chooses among them), the last equal to ``last.pt``; an architecture-1 run is resumed
    only as architecture 1."""
    out = tmp_path / "run"
    opts = dict(horizon=3, steps_per_epoch=1, batch=2, progress=False, architecture=1)
    train(tiny, out, "aem", epochs=2, keep_epochs=True, **opts)
    kept = sorted(p.name for p in out.glob("epoch*.pt"))
    assert kept == ["epoch01.pt", "epoch02.pt"]
    last, second = (torch.load(out / n, weights_only=False) for n in ("last.pt", "epoch02.pt"))
    assert "optimizer" not in second and second["architecture"] == 1
    assert all(torch.equal(last["state"][k], v) for k, v in second["state"].items())
    assert load_model(out / "epoch01.pt").architecture == 1
    with pytest.raises(ValueError, match="holds an architecture-1 model; this run asks for architecture 2"):
        train(tiny, out, "aem", epochs=3, resume=True, **dict(opts, architecture=2))


# -- the on-policy round: a planner's data, joined datasets, a run started from a checkpoint -------------
def test_an_on_policy_dataset_records_the_planner_with_exploration(tiny, tmp_path):
    """Episodes of a trained model's MPC with exploration noise: the specification names the model
    by path and SHA-256, the actions stay within the speed limit, and the options are checked."""
    import hashlib

    from control import Robot

    run = tmp_path / "aem"
    train(tiny, run, "aem", horizon=3, epochs=1, steps_per_epoch=1, batch=2, progress=False)
    opts = dict(
        model=str(run / "best.pt"),
        exploration=0.3,
        mpc=dict(horizon=2, candidates=8, tail=1, goals=dict(samples=4, every=3, settle=3, score_from=1)),
        tasks=["suppress", "focus"],
    )
    out = tmp_path / "on"
    generate_dataset(
        "P1", out, 2, image_size=16, points_per_wavelength=8, actions=6, workers=1, progress=False,
        policy="on_policy", policy_options=opts, seed=1000,
    )  # fmt: skip
    spec = json.loads((out / "dataset.json").read_text())
    assert spec["policy"] == "on_policy"
    assert spec["policy_options"]["model_sha256"] == hashlib.sha256((run / "best.pt").read_bytes()).hexdigest()
    (shard,) = dataset_files(out)
    acts = np.concatenate([read_episode(shard, e)["actions"] for e in (0, 1)])
    assert np.abs(acts).max() <= Robot("P1").max_rate * (1 + 1e-9)
    with pytest.raises(ValueError, match="needs policy_options with"):
        generate_dataset("P1", tmp_path / "x", 1, image_size=16, points_per_wavelength=8, policy="on_policy")
    with pytest.raises(ValueError, match="the 'random' policy takes none"):
        generate_dataset("P1", tmp_path / "y", 1, image_size=16, points_per_wavelength=8, policy_options=opts)


def test_a_goal_path_dataset_holds_the_layouts_the_model_search_chose(tiny, tmp_path):
    """An active round's data: the episode's first held layout is the first move of the model's
    goal search from the episode's start (the same draws), and the options are checked."""
    import control
    from learning.generation import _policy_options

    run = tmp_path / "aem"
    train(tiny, run, "aem", horizon=3, epochs=1, steps_per_epoch=1, batch=2, progress=False)
    opts = dict(model=str(run / "best.pt"), tasks=["focus"], searches=6, samples=64, spread=0.02)
    out = tmp_path / "goals"
    generate_dataset(
        "P1", out, 1, image_size=16, points_per_wavelength=8, actions=150, workers=1, progress=False,
        policy="goal_path", policy_options=opts, seed=2000,
    )  # fmt: skip
    (shard,) = dataset_files(out)
    ep = read_episode(shard, 0)
    model = load_model(run / "best.pt")
    start = control.Robot("P1").config.initial_state(0, "train", seed=2000)
    from control.scenarios import stream_rng

    path = control.GoalSearch(samples=opts["samples"]).path(
        model, control.get_task("focus"), control.Robot("P1"), stream_rng("policy", "train", 2000, 0, 3),
        float(model.reference_energy), start, opts["searches"],
    )  # fmt: skip
    assert len(path) > 1  # the search moved: the episode's trips go through its goals, not back to the start
    still = np.all(ep["actions"] == 0.0, axis=1)
    first_held = ep["states"][1:][still][0]
    np.testing.assert_allclose(first_held, path[1], atol=1e-6)
    with pytest.raises(ValueError, match=r"goal_path data policy needs policy_options with \['model', 'tasks'"):
        _policy_options("goal_path", dict(model=opts["model"]))
    with pytest.raises(ValueError, match="at least 1 sampled layout"):
        _policy_options("goal_path", dict(opts, samples=0))
    with pytest.raises(ValueError, match="whole number of searches >= 0"):
        _policy_options("goal_path", dict(opts, searches=1.5))
    with pytest.raises(ValueError, match="spread is a share"):
        _policy_options("goal_path", dict(opts, spread=-0.1))


def test_windows_join_folders_and_refuse_other_grids(tiny, tmp_path):
    one = WindowDataset(tiny, horizon=3)
    both = WindowDataset([tiny, tiny], horizon=3)
    assert len(both) == 2 * len(one)
    assert both.episodes() == one.episodes() + [1_000_000 + e for e in one.episodes()]
    assert len(WindowDataset([tiny, tiny], horizon=3, episodes=[1_000_000])) == len(
        WindowDataset(tiny, horizon=3, episodes=[0])
    )
    other = tmp_path / "P1-32"
    generate_dataset("P1", other, 1, image_size=32, points_per_wavelength=8, actions=6, workers=1, progress=False)
    with pytest.raises(ValueError, match="cannot be joined .* image_size = 32 there, 16 here"):
        WindowDataset([tiny, other], horizon=3)


def test_a_run_started_from_a_checkpoint_starts_at_its_weights(tiny, tmp_path):
    """``init_from``: the fresh run's first validation loss (after one step at a tiny learning rate)
    is the checkpoint's, not a new initialization's; another model is refused."""
    from learning.training import evaluate_loss

    base = tmp_path / "base"
    net, _ = train(tiny, base, "aem", horizon=3, epochs=2, steps_per_epoch=3, batch=2, progress=False)
    ck = torch.load(base / "last.pt", weights_only=False)
    net2, _ = train(
        [tiny, tiny], tmp_path / "tuned", "aem", horizon=3, epochs=1, steps_per_epoch=1, batch=2, lr=1e-9,
        progress=False, init_from=str(base / "last.pt"),
    )  # fmt: skip
    for k, v in ck["state"].items():
        assert torch.allclose(net2.state_dict()[k], v, rtol=1e-6, atol=1e-6), k
    val = WindowDataset(tiny, horizon=3)
    assert evaluate_loss(net2, val, "cpu", net2.norm, 4) == pytest.approx(
        evaluate_loss(net, val, "cpu", net.norm, 4), rel=1e-4
    )
    with pytest.raises(ValueError, match="holds a aem model .* this run trains node"):
        train(tiny, tmp_path / "n", "node", horizon=3, epochs=1, steps_per_epoch=1, batch=2, progress=False,
              init_from=str(base / "last.pt"))  # fmt: skip


# -- checkpoints: one owner, a directed graph ------------------------------------------------------
SHIPPED_P2 = Path(__file__).resolve().parents[1] / "studies" / "checkpoints" / "quick" / "P2"


def test_loading_a_shipped_model_imports_neither_the_trainer_h5py_nor_the_environment():
    """``from learning import load_model`` on a shipped checkpoint: the models and their configuration
    load; the trainer, the HDF5 format, the data generation, the environment and the FDTD do not."""
    code = (
        "import sys\n"
        "from learning import load_model\n"
        f"a = load_model({str(SHIPPED_P2 / 'aem-seed0.pt')!r}, 'P2')\n"
        f"n = load_model({str(SHIPPED_P2 / 'node-seed0.pt')!r}, 'P2')\n"
        "print(type(a).__name__, type(n).__name__)\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == "AEM NODE"
    loaded = set(out[1].split())
    heavy = ("h5py", "gymnasium", "learning.training", "learning.generation", "learning.datasets", "learning.windows")
    heavy += ("control.env", "control.gbo", "scatter.fdtd")
    assert not loaded & set(heavy), sorted(loaded & set(heavy))
    assert "control.scenarios" in loaded  # the configuration a model is built for: all it needs of control


def test_a_checkpoint_of_an_unknown_kind_names_it_and_the_valid_ones(tmp_path):
    ck = torch.load(SHIPPED_P2 / "aem-seed0.pt", weights_only=False)
    torch.save(dict(ck, model="lstm"), tmp_path / "odd.pt")
    with pytest.raises(ValueError, match=r"unknown model 'lstm' in .*odd\.pt; valid models are \['aem', "):
        load_model(tmp_path / "odd.pt")


def test_the_node_is_sized_to_the_aem_budget_and_refuses_no_size():
    """``build_model("node")`` matches the AEM's parameter count within 10 %; a NODE given neither its
    width nor a budget is refused."""
    from learning.node import NODE

    aem = parameter_count(build_model("aem", SPEC, NORM))
    node = build_model("node", SPEC, NORM)
    assert abs(parameter_count(node) - aem) <= 0.1 * aem
    assert NODE(SPEC, NORM, budget=aem).width == node.width
    with pytest.raises(ValueError, match="hidden width or a parameter budget"):
        NODE(SPEC, NORM)
