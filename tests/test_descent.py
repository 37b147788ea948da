"""The descent data policy: a (1+1)-ES on a measured signal (a known landscape, then the FDTD dataset)."""

import json

import numpy as np
import pytest

import control
from learning import WindowDataset
from learning.datasets import dataset_files, first_episodes, read_episode, read_holds
from learning.generation import generate_dataset

MINIMUM = np.array([5.0, -3.0])  # P1's one centre


def landscape(d):
    """E_sc of a P1 layout: one quadratic valley of depth 1 at MINIMUM."""
    return 1.0 + ((np.asarray(d) - MINIMUM) ** 2).sum()


class ValleyEnv:
    """P1 on a known landscape: ``info["E_sc"]`` is the landscape, but 100 (a transient) during a move
    and for the 3 actions after one. A policy that measured the transient would see nothing."""

    def __init__(self):
        self.robot = control.Robot("P1")

    def reset(self, state):
        self.d, self.since_move = np.asarray(state, float), 99
        return {"state": self.d.copy()}, {}

    def step(self, a):
        rb = self.robot
        new = np.clip(self.d + np.asarray(a) * rb.interval, rb.lower, rb.upper)
        moved = np.max(np.abs(new - self.d)) > 0
        self.d, self.since_move = new, 0 if moved else self.since_move + 1
        value = 100.0 if self.since_move < 3 else landscape(self.d)
        return {"state": self.d.copy()}, {"E_sc": np.full(4, value), "E_focus": np.full(4, -value)}


def _run(policy, env, state, actions):
    obs, info = env.reset(state)
    policy.reset(0)
    for _ in range(actions):
        obs, info = env.step(policy.act(obs, info))
    return policy


def test_the_chain_descends_the_measured_valley_and_measures_past_the_transient():
    env = ValleyEnv()
    start = np.array([-6.0, 6.0])
    pol = _run(control.DescentPolicy("P1", "suppress", hold=8, measure=3, warmup=8), env, start, 3000)
    values = np.array([r["value"] for r in pol.records])
    states = np.array([r["state"] for r in pol.records])
    # every measurement is the landscape's value where the hold was: never the transient
    np.testing.assert_allclose(values, [landscape(s) for s in states], rtol=1e-12)
    best = min(values)
    assert landscape(start) > 100 and best < 1.05  # from 140 to within 0.05 of the valley's floor
    incumbent = None
    for r in pol.records:  # elitist: a candidate is kept exactly when it beats the incumbent
        if r["kind"] == "candidate":
            assert r["accepted"] == (r["value"] < incumbent)
        if r["accepted"]:
            incumbent = r["value"]
    assert np.max(np.abs(pol.chain()["incumbent"] - MINIMUM)) < 0.3


def test_the_one_fifth_rule_widens_after_a_success_and_narrows_after_a_failure():
    pol = control.DescentPolicy("P1", "focus", step=0.1)
    pol._incumbent, pol._value, pol._kind = np.zeros(2), 1.0, "candidate"
    pol._judge(np.ones(2), 2.0)  # focus: more is better
    assert pol._step == pytest.approx(0.15) and pol._value == 2.0
    pol._kind = "candidate"
    pol._judge(np.zeros(2), 0.5)
    assert pol._step == pytest.approx(0.15 * 1.5**-0.25) and pol._value == 2.0
    # four failures undo one success: the rule's fixed point is a success rate of 1/5
    assert 1.5 * (1.5**-0.25) ** 4 == pytest.approx(1.0)


def test_a_stalled_chain_restarts_from_a_fresh_layout():
    env = ValleyEnv()
    pol = control.DescentPolicy("P1", "suppress", hold=4, measure=1, warmup=4, step=0.01, min_step=0.01, patience=2)
    _run(pol, env, MINIMUM, 400)  # at the minimum no candidate is better: fails at the smallest step
    kinds = [r["kind"] for r in pol.records]
    assert "restart" in kinds and pol.chain()["restarts"] >= 1


def test_a_chain_carries_across_episodes():
    env = ValleyEnv()
    first = _run(control.DescentPolicy("P1", "suppress", hold=8, measure=3, warmup=8), env, [-6.0, 6.0], 200)
    chain = json.loads(json.dumps(first.chain()))  # as a dataset stores it
    nxt = control.DescentPolicy("P1", "suppress", hold=8, measure=3, warmup=8, chain=chain)
    _run(nxt, env, chain["incumbent"], 40)
    assert nxt.records[0]["kind"] == "incumbent"
    np.testing.assert_allclose(nxt.records[0]["state"], chain["incumbent"])
    with pytest.raises(ValueError, match="start the episode at the incumbent"):
        _run(control.DescentPolicy("P1", "suppress", chain=chain), env, [0.0, 0.0], 1)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(stream="test"), "never 'test'"),
        (dict(hold=5, measure=5), "hold > measure"),
        (dict(warmup=2, measure=3), "warmup > measure"),
        (dict(step=0.5), "min_step <= step <= max_step"),
        (dict(min_step=0.0), "min_step <= step <= max_step"),
        (dict(hold=20.5), "whole numbers"),
        (dict(chain=dict(incumbent=[20.0, 0.0])), "feasible layout"),
        (dict(chain=dict(incumbent=[5.0, 5.0], value=float("nan"))), "finite"),
    ],
)
def test_impossible_descent_settings_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        control.DescentPolicy("P1", "suppress", **kwargs)


TINY = dict(image_size=16, frames=1, points_per_wavelength=8.0, actions=40, progress=False)
DESCENT = dict(tasks=["suppress", "focus"], chains=2, hold=8, measure=2, warmup=10)


def test_a_descent_dataset_chains_its_episodes_on_the_fdtd(tmp_path):
    shards = generate_dataset("P1", tmp_path / "d", 4, workers=2, policy="descent", policy_options=DESCENT, **TINY)
    assert [s.name for s in shards] == ["shard-000.h5", "shard-001.h5"]
    for chain in (0, 1):  # shard w holds chain w: episodes w, w + 2
        first, second = read_holds(shards[chain], chain), read_holds(shards[chain], chain + 2)
        assert first["chain"]["task"] == second["chain"]["task"] == DESCENT["tasks"][chain]
        np.testing.assert_allclose(second["states"][0], first["chain"]["incumbent"])  # it goes on from there
        ep = read_episode(shards[chain], chain + 2)
        np.testing.assert_allclose(ep["states"][0], first["chain"]["incumbent"])
        # the first hold re-measures the incumbent: the mean over the warmup's last 2 actions
        column = "E_sc" if chain == 0 else "E_focus"
        assert second["values"][0] == pytest.approx(ep[column][8:10].mean(), rel=1e-12)
        assert second["kinds"][0] == "incumbent" and set(second["kinds"][1:]) <= {"candidate", "restart"}
    assert len(dataset_files(tmp_path / "d")) == 2


def test_the_first_episodes_of_a_descent_set_are_the_shorter_set(tmp_path):
    # a learning curve's nested budgets: the first 3 of 4 episodes, cut from the longer set, are the
    # 3-episode set generated afresh; episode 2 goes on from chain 0's episode 0, so the cut keeps a
    # chain's continuation (each chain's episodes depend only on the chain's earlier ones)
    long = dict(policy="descent", policy_options=DESCENT, **TINY)
    generate_dataset("P1", tmp_path / "four", 4, workers=2, **long)
    generate_dataset("P1", tmp_path / "three", 3, workers=2, **long)
    cut = first_episodes(tmp_path / "four", tmp_path / "cut", 3)
    fresh = dataset_files(tmp_path / "three")
    for e in (0, 1, 2):
        a, b = read_episode(cut[e % 2], e), read_episode(fresh[e % 2], e)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        ha, hb = read_holds(cut[e % 2], e), read_holds(fresh[e % 2], e)
        assert ha["chain"] == hb["chain"]
        for k in ("states", "values", "kinds", "accepted"):
            np.testing.assert_array_equal(ha[k], hb[k], err_msg=k)
    # the cut folder is a dataset of 3 episodes: generation resumes it without running the FDTD
    assert generate_dataset("P1", tmp_path / "cut", 3, workers=2, **long) == cut
    assert WindowDataset(tmp_path / "cut", horizon=4).episodes() == [0, 1, 2]
    assert first_episodes(tmp_path / "four", tmp_path / "cut", 3) == cut  # done already: left as it is
    with pytest.raises(ValueError, match="another dataset"):
        first_episodes(tmp_path / "four", tmp_path / "cut", 2)
    for bad in (0, 5, 2.5):
        with pytest.raises(ValueError, match=r"episodes must be an integer in \[1, 4\]"):
            first_episodes(tmp_path / "four", tmp_path / f"bad{bad}", bad)


@pytest.mark.parametrize(
    "options, workers, match",
    [
        (dict(DESCENT, chains=0), 1, "chains >= 1"),
        (dict(DESCENT, chains=3), 2, "must divide"),
        (dict(DESCENT, warmup=30, hold=20), 1, "exceed it"),
        (dict(DESCENT, spread=0.1), 1, "unknown descent options"),
        (dict(DESCENT, tasks=[]), 1, "at least one task"),
        (dict(DESCENT, tasks=["lens"]), 1, "unknown task"),
        (dict(tasks=["focus"]), 1, "needs policy_options"),
        (dict(DESCENT, migrate=2), 1, r"whole number in \[0, chains - 1 = 1\]"),
        (dict(DESCENT, migrate=True), 1, "whole number in"),
        (dict(DESCENT, migrate=1, migrate_from="random"), 1, r"valid orders are \['best', 'nearest'\]"),
        (dict(DESCENT, migrate=1, migrate_from="nearest"), 1, "a task family's descent set"),
    ],
)
def test_impossible_descent_datasets_are_refused(tmp_path, options, workers, match):
    with pytest.raises(ValueError, match=match):
        generate_dataset("P1", tmp_path / "d", 2, workers=workers, policy="descent", policy_options=options, **TINY)


def test_a_descent_dataset_never_draws_from_the_test_stream(tmp_path):
    with pytest.raises(ValueError, match="never 'test'"):
        generate_dataset(
            "P1", tmp_path / "d", 2, workers=1, policy="descent", policy_options=DESCENT, stream="test", **TINY
        )


def test_models_train_on_their_own_data_joined_with_a_shared_descent_set(tmp_path):
    import json as _json

    from studies.models import train_models

    data = dict(
        episodes=2,
        actions=40,
        policy="travel_hold",
        image_size=16,
        points_per_wavelength=8.0,
        descent=dict(episodes=2, seed=100, **{k: v for k, v in DESCENT.items()}),
    )
    training = dict(preset="cpu", horizon=4, epochs=1, steps_per_epoch=2, batch=2, lr=1e-3, robot_encoder="cylinders")
    models = train_models(
        tmp_path, ["P1"], ["node"], data=data, training=training, seeds=[0, 1], workers=1, progress=False
    )
    manifest = _json.loads((models / "MANIFEST.json").read_text())["models"]
    assert len(manifest) == 2
    for entry in manifest.values():
        assert entry["dataset"]["policy"] == "travel_hold"
        (joined,) = entry["joined"]  # one shared descent set, the same for both seeds
        assert joined["policy"] == "descent" and joined["seed"] == 100 and joined["policy_options"]["chains"] == 2
        assert "--policy descent --tasks suppress focus --chains 2" in entry["commands"][1]
        assert f"--data data/P1/seed{entry['training_seed']} data/P1/descent100" in entry["commands"][2]
    assert (tmp_path / "data" / "P1" / "descent100" / "dataset.json").exists()
    # the model's layouts are both datasets' starts: the held-out check sees the descent chains too
    from learning.checkpoints import load_model

    model = load_model(models / "P1" / "node-seed0.pt", config="P1")
    assert len(model.dataset_layouts) == 2 + 2


def test_the_generate_command_takes_descent_settings_only_with_the_descent_policy(tmp_path, capsys):
    from learning.generation import main

    with pytest.raises(SystemExit):
        main(["--config", "P1", "--out", str(tmp_path / "d"), "--policy", "travel_hold", "--chains", "2"])
    assert "settings of --policy descent" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--config", "P1", "--out", str(tmp_path / "d"), "--policy", "descent", "--descent", "hold"])
    assert "KEY=VALUE" in capsys.readouterr().err
    with pytest.raises(ValueError, match="exceed it"):  # the settings reach the dataset's checks
        main(
            [
                "--config",
                "P1",
                "--out",
                str(tmp_path / "d"),
                "--policy",
                "descent",
                "--ppw",
                "8",
                "--image-size",
                "16",
                "--episodes",
                "2",
                "--workers",
                "1",
                "--descent",
                "warmup=150",
                "hold=60",
            ]
        )


def test_an_episode_that_ends_on_the_way_to_a_restart_hands_the_restart_on():
    env = ValleyEnv()
    pol = control.DescentPolicy("P1", "suppress", hold=4, measure=1, warmup=4, step=0.01, min_step=0.01, patience=2)
    _run(pol, env, MINIMUM, 400)
    kinds = [r["kind"] for r in pol.records]
    cut = kinds.index("restart")  # stop the episode on the way to the first restart's layout
    pol = control.DescentPolicy("P1", "suppress", hold=4, measure=1, warmup=4, step=0.01, min_step=0.01, patience=2)
    actions = 0
    obs, info = env.reset(MINIMUM)
    pol.reset(0)
    while len(pol.records) < cut or pol._kind != "restart":
        obs, info = env.step(pol.act(obs, info))
        actions += 1
    chain = pol.chain()
    assert chain["fails"] >= 2 and chain["restarts"] == 0  # the restart has not happened yet
    nxt = control.DescentPolicy(
        "P1", "suppress", hold=4, measure=1, warmup=4, step=0.01, min_step=0.01, patience=2, chain=chain
    )
    _run(nxt, env, chain["incumbent"], 100)  # warm-up, a trip of up to 64 actions, a hold
    assert [r["kind"] for r in nxt.records][:2] == ["incumbent", "restart"]  # straight after its first hold


def test_a_migrant_is_tried_after_the_first_hold_and_kept_only_if_better():
    env = ValleyEnv()
    start = np.array([-6.0, 6.0])
    chain = dict(incumbent=start.tolist(), value=None, step=0.1, fails=0, migrants=[[-2.0, 2.0], [-7.0, 7.0]])
    pol = _run(control.DescentPolicy("P1", "suppress", hold=8, measure=3, warmup=8, chain=chain), env, start, 200)
    first, better, worse = pol.records[:3]
    assert [first["kind"], better["kind"], worse["kind"]] == ["incumbent", "migrant", "migrant"]
    # each migrant travelled to, held and measured on the chain's own signal (the valley)
    np.testing.assert_allclose(better["state"], [-2.0, 2.0])
    np.testing.assert_allclose(worse["state"], [-7.0, 7.0])
    assert better["value"] == pytest.approx(landscape([-2.0, 2.0])) and better["accepted"]
    assert not worse["accepted"]  # worse than the incumbent it replaced
    # a migrant leaves the 1/5 rule's step alone; the Gaussian proposals go on about the kept one
    assert better["step"] == worse["step"] == 0.1
    assert pol.records[3]["kind"] == "candidate"
    with pytest.raises(ValueError, match="migrants must be feasible layouts"):
        control.DescentPolicy("P1", "suppress", chain=dict(chain, migrants=[[20.0, 0.0]]))


def test_migrating_chains_try_the_best_other_incumbents_of_the_segment_before(tmp_path):
    options = dict(tasks=["suppress"], chains=2, hold=8, measure=2, warmup=10, migrate=1)
    tiny = dict(TINY, actions=120)
    shards = generate_dataset("P1", tmp_path / "d", 4, workers=2, policy="descent", policy_options=options, **tiny)
    for chain in (0, 1):
        other = read_holds(shards[1 - chain], 1 - chain)["chain"]  # the other chain's first episode
        second = read_holds(shards[chain], chain + 2)
        assert second["kinds"][:2].tolist() == ["incumbent", "migrant"]
        np.testing.assert_allclose(second["states"][1], other["incumbent"])  # travelled there and held
        # kept exactly when it measured better than the re-measured incumbent
        assert second["accepted"][1] == (second["values"][1] < second["values"][0])


def test_nearest_migrants_come_from_the_chains_of_the_nearest_tasks(tmp_path):
    from control.families import get_family

    fam = get_family("suppress")
    options = dict(tasks=["suppress"], chains=16, hold=8, measure=2, warmup=10, migrate=3, migrate_from="nearest")
    generate_dataset(
        "P1", tmp_path / "d", 17, workers=1, policy="descent", policy_options=options, family="suppress", **TINY
    )
    (shard,) = dataset_files(tmp_path / "d")
    handed = read_holds(shard, 16)["chain"]["migrants"]  # chain 0's second episode, from segment 0
    tasks = fam.tasks("train")
    nearest = sorted(range(1, 16), key=lambda j: tasks[0].distance(tasks[j]))[:3]
    np.testing.assert_allclose(handed, [read_holds(shard, j)["chain"]["incumbent"] for j in nearest])
