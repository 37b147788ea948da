"""learning.sac: the model-free SAC baseline (what it sees, its action map, training, saving,
loading, resume after an interruption, bad input, evaluation through control.evaluate)."""

import dataclasses
import json
import math

import numpy as np
import pytest

from control.evaluation import evaluate
from learning.sac import (
    PRESETS,
    Preprocessing,
    SACConfig,
    SACPolicy,
    TrainingStreams,
    base_env,
    main,
    sac_env,
    train_sac,
)

#: the smoke preset, smaller: seconds per run on the coarse grid, without the on-disk incident cache
TINY = dataclasses.replace(PRESETS["smoke"], budget=60, learning_starts=20, checkpoint_every=20, reward_scale=1.0)


def _coarse_env(family=None, task="suppress"):
    return base_env("P2", task, family, PRESETS["smoke"], incident_cache=False)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("sac")
    policy = train_sac("P2", "suppress", out=out, cfg=TINY, progress=False, incident_cache=False)
    return out, policy


@pytest.mark.parametrize("family", [None, "focus"])
def test_observation_lies_in_its_space_and_actions_are_exact_at_the_bounds(family):
    task = "suppress" if family is None else "focus"
    env, prep = sac_env("P2", task, family, PRESETS["smoke"], scale=2.0, incident_cache=False)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert ("task" in obs) == (family is not None)
    rate = env.unwrapped.robot.max_rate
    assert rate == pytest.approx(250.0)
    n = env.action_space.shape[0]
    assert env.action_space.low.tolist() == [-1.0] * n and env.action_space.high.tolist() == [1.0] * n
    for u in (np.ones(n), -np.ones(n)):
        assert env.action(u).tolist() == (u * rate).tolist()  # gymnasium's RescaleAction: +-1 -> +-250 m/s
        assert prep.action(u).tolist() == (u * rate).tolist()  # the trained policy's map, the same
        obs, reward, _, _, info = env.step(u)
        assert info["commanded"].tolist() == (u * rate).tolist()
        assert env.observation_space.contains(obs)
        assert math.isfinite(reward)
    u = np.random.default_rng(0).uniform(-1, 1, n)
    assert np.allclose(prep.action(u), env.action(u), rtol=0, atol=1e-12)


def test_state_and_task_normalized_by_the_bounds_and_the_half_width():
    env = _coarse_env(family="focus", task="focus")
    prep = Preprocessing.of(env, PRESETS["smoke"])
    obs, _ = env.reset(seed=0, options={"stream": "train", "task_stream": "train"})
    lo, hi = env.robot.lower, env.robot.upper
    seen = prep.observation(dict(obs, state=lo.copy()))
    assert seen["state"].tolist() == [-1.0] * len(lo)
    assert prep.observation(dict(obs, state=hi.copy()))["state"].tolist() == [1.0] * len(hi)
    assert np.allclose(seen["task"], obs["task"] / 15.0, atol=1e-6)
    assert seen["image"].shape == (env.n_frames, 8, 8)
    fixed = dataclasses.replace(prep, task=False)
    with pytest.raises(ValueError, match="trained on the fixed task"):
        fixed.observation(obs)
    with pytest.raises(ValueError, match="carries no task"):
        prep.observation({k: v for k, v in obs.items() if k != "task"})


def test_training_resets_only_on_the_train_streams():
    env = TrainingStreams(_coarse_env(family="suppress"))
    for _ in range(3):
        env.reset()
        assert env.unwrapped.task_spec in env.unwrapped.family.tasks("train")
    with pytest.raises(ValueError, match="train stream only"):
        env.reset(options={"stream": "test"})
    with pytest.raises(ValueError, match="train stream only"):
        env.reset(options={"task_stream": "test"})


def test_smoke_training_saves_and_the_loaded_policy_acts_as_the_trained_one(trained):
    out, policy = trained
    for name in ("config.json", "policy.json", "model.zip", "summary.json", "checkpoint.json"):
        assert (out / name).exists(), name
    record = json.loads((out / "config.json").read_text())
    assert record["sac"]["budget"] == TINY.budget and record["versions"]["stable_baselines3"]
    assert json.loads((out / "summary.json").read_text())["actions"] == TINY.budget
    loaded = SACPolicy.load(out)
    assert loaded.name == "sac"
    env = _coarse_env()
    obs, info = env.reset(seed=1)
    for _ in range(3):
        a, b = policy.act(obs, info), loaded.act(obs, info)
        assert a.tolist() == b.tolist()
        assert np.all(np.abs(a) <= env.robot.max_rate)
        obs, _, _, _, info = env.step(a)


def test_evaluation_of_the_smoke_policy_on_a_test_layout(trained):
    _, policy = trained
    env = _coarse_env()
    ro = evaluate(
        env, policy, run=0, window=(0.5 * env.episode_actions * env.interval, env.episode_actions * env.interval)
    )
    assert ro.row["method"] == "sac" and ro.row["actions"] == env.episode_actions
    assert math.isfinite(ro.row["metric"]) and ro.row["metric"] > 0


class _Kill(Exception):
    pass


def test_a_run_killed_between_checkpoints_resumes_and_spends_the_budget_exactly(tmp_path):
    from stable_baselines3.common.callbacks import BaseCallback

    class KillAt(BaseCallback):
        def _on_step(self):
            if self.num_timesteps == 30:
                raise _Kill
            return True

    with pytest.raises(_Kill):
        train_sac("P2", "suppress", out=tmp_path, cfg=TINY, progress=False, incident_cache=False, callback=KillAt())
    assert not (tmp_path / "model.zip").exists()
    assert json.loads((tmp_path / "checkpoint.json").read_text())["actions"] == 20  # the 10 after it are lost
    policy = train_sac("P2", "suppress", out=tmp_path, cfg=TINY, progress=False, incident_cache=False)
    assert policy.model.num_timesteps == TINY.budget
    assert policy.model.replay_buffer.size() == TINY.budget  # 20 kept + 40 new, none twice
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["actions"] == TINY.budget and summary["actions_this_process"] == TINY.budget - 20
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [f"{TINY.budget:08d}"]
    last = SACPolicy.load(tmp_path / "checkpoints" / f"{TINY.budget:08d}" / "model.zip")  # a checkpoint's
    obs, info = _coarse_env().reset(seed=0)
    assert last.act(obs, info).tolist() == policy.act(obs, info).tolist()
    # a finished run is loaded, not trained further
    again = train_sac("P2", "suppress", out=tmp_path, cfg=TINY, progress=False, incident_cache=False)
    assert again.model.num_timesteps == TINY.budget


def test_bad_settings_are_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="learning_starts"):
        SACConfig(budget=50, learning_starts=100)
    with pytest.raises(ValueError, match="image_pixels"):
        SACConfig(image_size=64, image_pixels=24)
    with pytest.raises(ValueError, match="gamma"):
        SACConfig(gamma=1.5)
    with pytest.raises(ValueError, match="points_per_wavelength"):
        SACConfig(points_per_wavelength=4)
    with pytest.raises(ValueError, match="unknown configuration"):
        train_sac("P9", "suppress", out=tmp_path, cfg=TINY, progress=False)
    with pytest.raises(ValueError, match="unknown task"):
        train_sac("P2", "heat", out=tmp_path, cfg=TINY, progress=False)
    with pytest.raises(ValueError, match="family"):
        train_sac("P2", "suppress", family="focus", out=tmp_path, cfg=TINY, progress=False)
    with pytest.raises(ValueError, match="no finished SAC run"):
        SACPolicy.load(tmp_path)


def test_a_folder_of_other_settings_is_refused(trained):
    out, _ = trained
    with pytest.raises(ValueError, match="another SAC run: sac.budget: 60 there, 80 asked"):
        train_sac("P2", "suppress", out=out, cfg=dataclasses.replace(TINY, budget=80), progress=False)


def test_the_command_line_trains_a_family_policy_on_its_training_tasks(tmp_path, capsys):
    main(
        ["--config", "P2", "--task", "focus", "--family", "focus", "--smoke", "--budget", "100", "--seed", "2"]
        + ["--out", str(tmp_path), "--no-progress"]
    )
    record = json.loads((tmp_path / "config.json").read_text())
    assert record["family"] == "focus" and record["sac"]["seed"] == 2 and record["sac"]["budget"] == 100
    assert record["reward_scale"] > 0 and record["calibration_actions"] == PRESETS["smoke"].episode_actions
    policy = SACPolicy.load(tmp_path)
    assert policy.prep.task
    with pytest.raises(SystemExit):
        main(["--config", "P2", "--task", "suppress", "--smoke", "--budget", "10", "--out", str(tmp_path / "x")])
    assert "learning_starts" in capsys.readouterr().err


@pytest.mark.slow
def test_the_smoke_preset_runs_from_the_module_command_line(tmp_path):
    """``python -m learning sac --smoke``: the whole preset (300 actions on the coarse grid) in a fresh process."""
    import subprocess
    import sys

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "learning", "sac", "--config", "P2", "--task", "suppress", "--smoke"]
    subprocess.run(cmd + ["--seed", "1", "--out", str(out), "--no-progress"], check=True, capture_output=True)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["actions"] == PRESETS["smoke"].budget == summary["replay_transitions"]
    assert json.loads((out / "config.json").read_text())["command"][-1] == "--no-progress"
    assert SACPolicy.load(out).act(*_coarse_env().reset(seed=0)).shape == (4,)
