"""Models that take the task (issue 31): the task vector ``(xs, ys, x_min, x_max, y_min, y_max)`` m of
:mod:`control.families` through the datasets, the windows, training, checkpoints, the models and the
planners; the shipped checkpoints predict bitwise as before."""

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from control.families import FAMILIES, fixed_task
from control.scenarios import get_configuration
from learning.checkpoints import build_model, load_model, read_checkpoint
from learning.datasets import dataset_files, read_task
from learning.generation import episode_task, generate_dataset
from learning.model import Normalization, fixed_task_vector
from learning.training import train
from learning.windows import WindowDataset

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_P2 = ROOT / "studies" / "checkpoints" / "quick" / "P2"
#: The shipped P2 models' predictions on a fixed input, computed at 50835fa (before task conditioning).
REFERENCE = Path(__file__).resolve().parent / "data" / "shipped_quick_P2_predictions.npz"

P2 = get_configuration("P2")
SPEC = dict(config="P2", frames=3, image_size=16, steps_per_action=8, state_size=P2.state_size, dt=1e-3 / 8)
NORM = Normalization(0.3, 100.0, *P2.state_bounds(), 250.0)


def _inputs(model):
    """The fixed input the reference was computed on: frames, the dataset's first layout, two
    sequences of three actions."""
    rng = np.random.default_rng(31)
    f, s = model.spec["frames"], model.spec["image_size"]
    img = (rng.standard_normal((f, s, s)) * model.norm.image).astype(np.float32)
    d0 = model.dataset_layouts[0]
    return {"image": img}, d0, rng.uniform(-1, 1, (2, 3, len(d0))) * 100.0


def _conditioned(name, seed=0, dtype=torch.float32):
    """A task-conditioned model of P2 with its parameters moved off their initial values (the
    region MLP's last layer starts at zero)."""
    torch.manual_seed(seed)
    m = build_model(name, SPEC, NORM, task_conditioned=True).to(dtype)
    with torch.no_grad():
        for p in m.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return m.eval()


# -- existing checkpoints ------------------------------------------------------------------------
def test_shipped_checkpoints_predict_bitwise_as_before_and_ignore_a_task():
    """A checkpoint written before task conditioning loads as a fixed-task model and predicts, warm
    and cold, the values computed before the change (to float32 round-off across installs); a task
    passed to it is checked and ignored (it predicts for its fixed task, bit for bit)."""
    torch.set_num_threads(1)
    ref = np.load(REFERENCE)
    for name in ("aem", "node"):
        m = load_model(SHIPPED_P2 / f"{name}-seed0.pt", "P2")
        assert m.task_conditioned is False and "task_conditioned" not in read_checkpoint(
            SHIPPED_P2 / f"{name}-seed0.pt"
        )
        obs, d0, acts = _inputs(m)
        warm = m.predict(obs, d0, acts, t0=0.05)
        cold = m.predict(obs, d0, acts, t0=0.05, cold=True)
        # bitwise in the environment that wrote the reference; a fresh install's builds of numpy and
        # torch round float32 differently along the 300-step rollout (measured 4.1e-6 relative)
        np.testing.assert_allclose(warm, ref[f"{name}_warm"], rtol=2e-5, atol=0)
        np.testing.assert_allclose(cold, ref[f"{name}_cold"], rtol=2e-5, atol=0)
        other = FAMILIES["suppress"].tasks("test")[0].vector()
        np.testing.assert_array_equal(m.predict(obs, d0, acts, t0=0.05, task=other), warm)


def test_the_fixed_task_vector_is_the_suppress_task_of_the_fixed_world():
    """A dataset without a family ran a suppress environment: the source at (-10, 0) and Omega; a
    family's models default to the family's task in the fixed world (focus: the quadrant)."""
    np.testing.assert_array_equal(fixed_task_vector({}), [-10.0, 0.0, -15.0, 15.0, -15.0, 15.0])
    np.testing.assert_array_equal(fixed_task_vector({"family": "focus"}), fixed_task("focus").vector())
    assert fixed_task("focus").vector()[2:].tolist() == [0.0, 15.0, 0.0, 15.0]


# -- the conditioned models --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["aem", "node"])
def test_a_conditioned_model_predicts_per_task_and_defaults_to_the_fixed_task(name):
    """Shapes; the default task is the explicit fixed task, bit for bit; one task (6,) is that task
    for every sequence; per-sequence tasks (B, 6) give each sequence its own prediction."""
    m = _conditioned(name)
    d0 = P2.initial_state(0, "train")
    obs = {"image": np.random.default_rng(0).standard_normal((3, 16, 16)).astype(np.float32)}
    acts = np.random.default_rng(1).uniform(-50, 50, (2, 4, len(d0)))
    default = m.predict(obs, d0, acts, t0=0.02)
    assert default.shape == (2, 2, 4 * 8) and np.isfinite(default).all() and (default >= 0).all()
    np.testing.assert_array_equal(m.predict(obs, d0, acts, t0=0.02, task=fixed_task("suppress").vector()), default)
    tasks = np.stack([t.vector() for t in FAMILIES["suppress"].tasks("train")[:2]])
    both = m.predict(obs, d0, acts, t0=0.02, task=tasks)
    for i in range(2):
        one = m.predict(obs, d0, acts[i : i + 1], t0=0.02, task=tasks[i])
        np.testing.assert_allclose(both[i], one[0], rtol=1e-5, atol=1e-7 * float(np.abs(one).max()))
    assert not np.allclose(both[0], default[0], rtol=1e-3)  # another source, another prediction


@pytest.mark.parametrize("name", ["aem", "node"])
def test_task_gradients_match_finite_differences(name):
    """In float64, the gradient of the predicted energies w.r.t. the task (autograd through the
    encoder, the delay, the latent integration and the readout) matches central differences; the
    source position moves both signals, the region moves ``E_focus``, and the AEM's ``E_sc`` (over
    Omega whatever the task) does not depend on the region at all."""
    m = _conditioned(name, dtype=torch.float64)
    d0 = P2.initial_state(3, "train")
    obs = {"image": np.zeros((3, 16, 16))}
    acts = torch.zeros(1, 6, len(d0), dtype=torch.float64)
    base = torch.tensor(FAMILIES["focus"].tasks("train")[1].vector(), dtype=torch.float64)

    def energies(task):  # cold start at 8 ms: the delay, the ramp and the region all matter
        out = m.predict_torch(obs, d0, acts, t0=0.008, cold=True, task=task[None])
        return out.sum(dim=-1)[0] / m.reference_energy  # (E_sc, E_focus) / E_ref summed over the steps

    task = base.clone().requires_grad_(True)
    e = energies(task)
    grads = torch.stack([torch.autograd.grad(e[s], task, retain_graph=True)[0] for s in range(2)])
    h = 1e-5
    fd = torch.zeros(2, 6, dtype=torch.float64)
    with torch.no_grad():
        for i in range(6):
            step = torch.zeros(6, dtype=torch.float64)
            step[i] = h
            fd[:, i] = (energies(base + step) - energies(base - step)) / (2 * h)
    scale = float(fd.abs().max())
    assert scale > 0
    np.testing.assert_allclose(grads.numpy(), fd.numpy(), rtol=1e-5, atol=1e-7 * scale)
    assert float(grads[:, :2].abs().min()) > 1e-6 * scale  # the source position moves E_sc and E_focus
    assert float(grads[1, 2:].abs().max()) > 1e-6 * scale  # the region moves E_focus
    if name == "aem":
        assert float(grads[0, 2:].abs().max()) == 0.0  # E_sc's readout ignores the region


def test_a_task_of_the_wrong_shape_is_refused_in_physical_words():
    """Every model, conditioned or not, refuses a task that is not (6,) or (B, 6) m."""
    d0 = P2.initial_state(0, "train")
    obs, acts = {"image": np.zeros((3, 16, 16))}, np.zeros((2, 3, len(d0)))
    fixed = build_model("aem", SPEC, NORM)
    for m in (_conditioned("aem"), _conditioned("node"), fixed):
        for bad in (np.zeros(5), np.zeros((3, 6)), np.zeros((2, 6, 1))):
            with pytest.raises(ValueError, match=r"shape \(6,\) .* in m|in m, of shape \(6,\)"):
                m.predict(obs, d0, acts, t0=0.01, task=bad)
        with pytest.raises(ValueError, match="finite m"):
            m.predict(obs, d0, acts, t0=0.01, task=np.full(6, np.nan))
    with pytest.raises(ValueError, match="not task-conditioned"):
        fixed(torch.zeros(1, 3, 16, 16), torch.zeros(1, 2, len(d0)), torch.zeros(1, 1, len(d0)), torch.zeros(1),
              task=torch.zeros(1, 6))  # fmt: skip


def test_a_conditioned_model_needs_the_pair_encoder_that_places_the_source():
    for name in ("aem", "node"):
        with pytest.raises(ValueError, match="needs the 'pairs' robot encoder"):
            build_model(name, SPEC, NORM, robot_encoder="cylinders", task_conditioned=True)
    from learning.training import TrainConfig

    with pytest.raises(ValueError, match="needs the 'pairs' robot encoder"):
        TrainConfig(robot_encoder="mlp", task_conditioned=True)
    with pytest.raises(ValueError, match="task_conditioned is True"):
        TrainConfig(task_conditioned="yes")


def test_the_conditioned_aem_reduces_to_the_plain_readout_at_initialization():
    """The region MLP's last layer starts at zero: a fresh conditioned AEM's readout is the
    unconditioned formula for every region."""
    m = build_model("aem", SPEC, NORM, task_conditioned=True)
    tasks = torch.tensor(np.stack([t.vector() for t in FAMILIES["focus"].tasks("train")[:3]]), dtype=torch.float32)
    plain = torch.nn.functional.softplus(m.readout @ m.basis + m.readout_bias[:, None]) * m.readout_mask
    w = m.readout_weights(tasks)
    assert w.shape == (3, m.channels, 2, m.basis.shape[-1])
    assert torch.equal(w, plain.view(1, m.channels, 2, -1).expand_as(w))


# -- data, windows, training, checkpoints --------------------------------------------------------------
@pytest.fixture(scope="module")
def relabelled(tmp_path_factory):
    """A tiny P1 dataset of the fixed task (its incident field is the one the other tests use),
    copied as a suppress-family dataset: each episode given family task ``e mod count`` as
    :func:`learning.generation.episode_task` assigns it. The windows and the training read only the
    records, so this tests them without an FDTD run per source (the generation itself: the slow test)."""
    base = tmp_path_factory.mktemp("fixed") / "P1"
    generate_dataset("P1", base, episodes=3, image_size=16, points_per_wavelength=8, actions=6, workers=2,
                     progress=False)  # fmt: skip
    folder = base.parent / "P1-family"
    shutil.copytree(base, folder)
    spec = dict(json.loads((folder / "dataset.json").read_text()), family="suppress")
    (folder / "dataset.json").write_text(json.dumps(spec))
    for shard in dataset_files(base):
        with h5py.File(folder / shard.name, "a") as f:
            f.attrs["family"] = "suppress"
            for e in f.attrs["episodes"]:
                f[f"episode_{int(e):05d}"].create_dataset("task", data=episode_task(spec, int(e)).vector())
    return base, folder


def test_windows_carry_their_episodes_task(relabelled):
    base, folder = relabelled
    fixed = WindowDataset(base, horizon=3)
    assert all(np.array_equal(fixed[i]["task"].numpy(), fixed_task_vector({})) for i in range(len(fixed)))
    fam = WindowDataset(folder, horizon=3)
    train_tasks = FAMILIES["suppress"].tasks("train")
    for i, (fi, e, _) in enumerate(fam.index):
        assert fam[i]["task"].dtype == torch.float32 and fam[i]["task"].shape == (6,)
        np.testing.assert_array_equal(fam[i]["task"].numpy(), train_tasks[e].vector().astype(np.float32))
    # the shard's family must be the folder's
    spec = json.loads((folder / "dataset.json").read_text())
    bad = folder.parent / "bad"
    bad.mkdir()
    (bad / "dataset.json").write_text(json.dumps(dict(spec, family="focus")))
    for s in ("shard-000.h5", "shard-001.h5"):
        (bad / s).symlink_to(folder / s)
    with pytest.raises(ValueError, match="shard-000.h5 does not match .*family = 'suppress' there, 'focus' here"):
        dataset_files(bad)


@pytest.mark.parametrize("name", ["aem", "node"])
def test_a_conditioned_model_trains_saves_and_loads_to_the_same_predictions(relabelled, tmp_path, name):
    """One epoch of a task-conditioned model on the family's windows; ``best.pt`` records the
    conditioning, loads as a conditioned model and predicts per task exactly as the trained one; a
    resume without the conditioning is refused by name."""
    _, folder = relabelled
    kw = dict(horizon=3, epochs=1, steps_per_epoch=2, batch=4, progress=False, threads=1)
    net, history = train(folder, tmp_path / name, name, task_conditioned=True, **kw)
    assert len(history) == 1 and net.task_conditioned
    ck = read_checkpoint(tmp_path / name / "best.pt")
    assert ck["task_conditioned"] is True and ck["spec"]["family"] == "suppress"
    loaded = load_model(tmp_path / name / "best.pt", "P1")
    assert loaded.task_conditioned and loaded.spec["family"] == "suppress"
    d0 = get_configuration("P1").initial_state(0, "train")
    obs = {"image": np.random.default_rng(2).standard_normal((3, 16, 16)).astype(np.float32)}
    acts = np.random.default_rng(3).uniform(-50, 50, (2, 4, 2))
    tasks = np.stack([t.vector() for t in FAMILIES["suppress"].tasks("validation")[:2]])
    net.eval()
    np.testing.assert_array_equal(loaded.predict(obs, d0, acts, t0=0.01, task=tasks),
                                  net.predict(obs, d0, acts, t0=0.01, task=tasks))  # fmt: skip
    with pytest.raises(ValueError, match="holds a task-conditioned model; this run trains a fixed-task"):
        train(folder, tmp_path / name, name, resume=True, **dict(kw, epochs=2))


def test_a_family_dataset_runs_only_policies_that_do_not_fix_the_task(tmp_path):
    valid = r"a family dataset runs the data policies \['random', 'travel_hold', 'descent'\]"
    for policy in ("on_policy", "goal_path"):  # a model's planner for one fixed task
        with pytest.raises(ValueError, match=valid):
            generate_dataset("P1", tmp_path / "d", 1, policy=policy, family="suppress", progress=False)
    with pytest.raises(
        ValueError, match=r"unknown task family 'nope'; valid families are \['focus', 'suppress', 'suppress_near'\]"
    ):
        generate_dataset("P1", tmp_path / "n", 1, family="nope", progress=False)


FAMILY_DESCENT = dict(tasks=["focus"], chains=16, hold=3, measure=1, warmup=3)


@pytest.mark.parametrize(
    "options, match",
    [
        (dict(FAMILY_DESCENT, tasks=["suppress"]), r"improves the family's 'focus' signal .* pass tasks = \['focus'\]"),
        (dict(FAMILY_DESCENT, tasks=["focus", "suppress"]), r"pass tasks = \['focus'\]"),
        (dict(FAMILY_DESCENT, chains=8), r"16 train tasks .* chains must be a multiple of 16 .* got chains = 8"),
    ],
)
def test_a_family_descent_set_keeps_one_task_per_chain(tmp_path, options, match):
    with pytest.raises(ValueError, match=match):
        generate_dataset("P1", tmp_path / "d", 16, policy="descent", policy_options=options, family="focus",
                         workers=1, progress=False)  # fmt: skip


@pytest.mark.slow
def test_a_family_descent_chain_measures_its_own_tasks_signal(tmp_path):
    """Chain c of a focus family's descent set runs training task c (its source and region) in every
    episode: episode c + 16 goes on from the incumbent episode c ended at, both record task c, and
    a hold's value is the E_focus (over the episode's task region) measured in the episode."""
    from learning.datasets import read_episode, read_holds

    kw = dict(image_size=16, frames=1, points_per_wavelength=8.0, actions=8, workers=1, progress=False)
    (shard,) = generate_dataset("P1", tmp_path / "d", 17, policy="descent", policy_options=FAMILY_DESCENT,
                                family="focus", **kw)  # fmt: skip
    tasks = FAMILIES["focus"].tasks("train")
    for e in (0, 1, 16):
        np.testing.assert_array_equal(read_task(shard, e), tasks[e % 16].vector())
    first, again = read_holds(shard, 0), read_holds(shard, 16)
    np.testing.assert_allclose(read_episode(shard, 16)["states"][0], first["chain"]["incumbent"])
    ep = read_episode(shard, 16)
    # the first hold re-measures the incumbent: the warmup's last action (measure = 1)
    assert again["values"][0] == pytest.approx(ep["E_focus"][2].mean(), rel=1e-12)
    assert again["kinds"][0] == "incumbent" and again["chain"]["task"] == "focus"


def test_each_episode_of_a_family_dataset_gets_a_task_of_its_stream():
    """Episode e of a family dataset: task e mod count of the dataset's stream (training tasks for
    training data, validation tasks for validation data, the held-out test tasks for evaluation data)."""
    for family in FAMILIES.values():
        for stream in ("train", "validation", "test"):
            tasks = family.tasks(stream)
            spec = dict(family=family.name, stream=stream)
            assert [episode_task(spec, e) for e in range(2 * len(tasks))] == [*tasks, *tasks]


@pytest.mark.slow
def test_a_family_dataset_records_each_episodes_task(tmp_path):
    """Generated in the family's environments (a suppress and a focus family, whose training tasks
    share their sources), each episode records training task e, the manifest the family, and a
    resume in another family (or none) is refused."""
    kw = dict(episodes=2, image_size=16, points_per_wavelength=8, actions=3, workers=1, progress=False)
    for name in ("suppress", "focus"):
        folder = tmp_path / name
        shards = generate_dataset("P1", folder, family=name, **kw)
        assert json.loads((folder / "dataset.json").read_text())["family"] == name
        for e in range(2):
            np.testing.assert_array_equal(read_task(shards[0], e), FAMILIES[name].tasks("train")[e].vector())
        w = WindowDataset(folder, horizon=2)
        assert {tuple(w[i]["task"].tolist()) for i in range(len(w))} == {
            tuple(t.vector().astype(np.float32).tolist()) for t in FAMILIES[name].tasks("train")[:2]
        }
    # one epoch of each conditioned model on the generated episodes; the checkpoint predicts as the model
    for model in ("aem", "node"):
        net, _ = train(tmp_path / "focus", tmp_path / f"run-{model}", model, task_conditioned=True, horizon=2,
                       epochs=1, steps_per_epoch=1, batch=2, progress=False, threads=1)  # fmt: skip
        loaded = load_model(tmp_path / f"run-{model}" / "best.pt", "P1")
        d0, obs = get_configuration("P1").initial_state(1, "train"), {"image": np.zeros((3, 16, 16), np.float32)}
        task = FAMILIES["focus"].tasks("test")[0].vector()
        net.eval()
        np.testing.assert_array_equal(loaded.predict(obs, d0, np.ones((2, 2)), t0=0.003, task=task),
                                      net.predict(obs, d0, np.ones((2, 2)), t0=0.003, task=task))  # fmt: skip
    with pytest.raises(ValueError, match="describes another dataset: family: 'focus' here, 'suppress' asked"):
        generate_dataset("P1", tmp_path / "focus", family="suppress", **kw)
    with pytest.raises(ValueError, match="describes another dataset: family: 'focus' here, None asked"):
        generate_dataset("P1", tmp_path / "focus", **kw)


# -- planners and recipes --------------------------------------------------------------------------------
class _Recorder:
    """A model of the planners' protocol that records the task it is asked for (None: none passed)."""

    reference_energy = 1.0

    def __init__(self):
        self.tasks = []

    def predict(self, observation, robot_state, actions, t0=0.0, cold=False, **task):
        self.tasks.append(task.get("task"))
        return np.ones(
            (np.asarray(actions).reshape(-1, *np.shape(actions)[-2:]).shape[0], 2, 8 * np.shape(actions)[-2])
        )

    def predict_torch(self, observation, robot_state, actions, t0=0.0, cold=False, **task):
        self.tasks.append(task.get("task"))
        return (actions**2).sum(-1).repeat_interleave(8, dim=-1)[:, None].expand(-1, 2, -1)


def test_planners_and_goal_search_pass_the_observed_task():
    from control import GoalSearch, GradientMPC, RandomShootingMPC, Robot, get_task

    robot = Robot("P1")
    d0 = robot.config.initial_state(0, "train")
    vector = FAMILIES["suppress"].tasks("train")[2].vector()
    for make in (
        lambda m: RandomShootingMPC(m, "suppress", robot, horizon=2, candidates=4, refine=1),
        lambda m: GradientMPC(m, "suppress", robot, horizon=2, iterations=1),
        lambda m: RandomShootingMPC(m, "suppress", robot, horizon=2, candidates=4, goals=dict(samples=4)),
    ):
        for obs, expect in (
            ({"state": d0, "image": np.zeros((3, 8, 8))}, None),
            ({"state": d0, "task": vector}, vector),
        ):
            model = _Recorder()
            planner = make(model)
            planner.reset(0)
            planner.act(dict(obs, image=np.zeros((3, 8, 8))), {"time": 0.01})
            assert model.tasks and all(t is expect for t in model.tasks)
    model = _Recorder()
    GoalSearch(samples=4).path(model, get_task("suppress"), robot, np.random.default_rng(0), 1.0, d0, 1,
                               task_vector=vector)  # fmt: skip
    assert model.tasks and all(np.array_equal(t, vector) for t in model.tasks)


def test_a_recipe_with_a_family_trains_conditioned_models_and_old_recipes_are_unchanged():
    from studies.models import recipe

    old = dict(preset="cpu", horizon=20, epochs=2, steps_per_epoch=10, batch=4, lr=1e-3)
    assert "task_conditioned" not in recipe(old) and recipe(dict(old, family=None)) == recipe(old)
    assert recipe(dict(old, family="focus")) == dict(recipe(old), task_conditioned=True)
    with pytest.raises(ValueError, match="unknown task family 'nope'"):
        recipe(dict(old, family="nope"))


def test_the_command_lines_take_the_family_and_the_conditioning(relabelled, tmp_path, monkeypatch):
    """``learning train --task-conditioned`` trains a conditioned model; ``learning generate --family``
    reaches the generation (an unknown family is refused by name, before any episode runs)."""
    from learning import generation
    from learning.training import main

    _, folder = relabelled
    out = tmp_path / "run"
    main(["--data", str(folder), "--out", str(out), "--model", "node", "--horizon", "3", "--task-conditioned"]
         + ["--epochs", "1", "--steps-per-epoch", "1", "--batch", "2", "--device", "cpu"])  # fmt: skip
    assert json.loads((out / "config.json").read_text())["task_conditioned"] is True
    assert read_checkpoint(out / "last.pt")["task_conditioned"] is True
    asked = {}
    monkeypatch.setattr(generation, "generate_dataset", lambda *a, **kw: asked.update(kw) or [])
    generation.main(["--config", "P1", "--out", str(tmp_path / "d"), "--family", "focus", "--policy", "random"])
    assert asked["family"] == "focus"
    monkeypatch.undo()
    with pytest.raises(ValueError, match="unknown task family 'nope'"):
        generation.main(["--config", "P1", "--out", str(tmp_path / "d"), "--family", "nope"])
