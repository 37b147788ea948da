"""The comparison study: wiring at its smoke size, resume, bad input, models folders and their
held-out checks, the report's arithmetic and intervals, the results page, and the shipped
checkpoints."""

import json

import numpy as np
import pandas as pd
import pytest

from studies import table1
from studies.intervals import classify, ratio_interval
from studies.models import SHIPPED, check_held_out, load_models
from studies.table1_report import compare, goal_table, goals, results_page, summarize


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("t1") / "table1"
    df = table1.main(["--smoke", "--out", str(out), "--workers", "1"])
    return out, df


def test_smoke_wiring(smoke):
    out, df = smoke
    assert {"config", "task", "method", "training_seed", "seed", "metric", "plan_s_per_action"} <= set(df.columns)
    assert set(df.method) == set(table1.METHODS) and set(df.task) == set(table1.TASK_NAMES)
    # per task: random, gbo, optimum once; node and aem once per training seed (2 in the smoke preset)
    assert len(df) == 2 * (3 + 2 * 2) and df.metric.notna().all() and (df.metric >= 0).all()
    assert sorted(df[df.method == "aem"].training_seed.unique()) == [0, 1]
    for name in (
        "table1.md",
        "table1.tex",
        "goals.md",
        "goals.csv",
        "comparison.csv",
        "summary.csv",
        "results.md",
        "results.json",
        "fig4.png",
        "timeseries.png",
        "control.gif",
        "models/MANIFEST.json",
        "models/P1/aem-seed0.pt",
        "models/P1/node-seed1.pt",
        "timings.csv",
    ):
        assert (out / name).stat().st_size > 0
    # every method starts run 0 from the first test layout (GBO optimizes from it, then holds its optimum)
    from control.scenarios import get_configuration

    first = get_configuration("P1").initial_state(0, "test")
    gbo = df[df.method == "gbo"]
    assert gbo.metric_tmatrix.notna().all()
    for task in table1.TASK_NAMES:
        starts = {
            m: json.loads((out / "runs" / f"P1_{task}_{m}_00.json").read_text())["states"][0]
            for m in ("random", "node_t0", "node_t1", "aem_t0", "aem_t1")
        }
        assert all(s == pytest.approx(first, abs=1e-12) for s in starts.values())
        start = [float(v) for v in gbo[gbo.task == task].gbo_start.iloc[0].split()]
        assert start == pytest.approx(first, abs=1e-5)
        # the optimum's starts include run 0's, so its T-matrix value is at least as good as the single start's
        opt = df[(df.method == "optimum") & (df.task == task)].iloc[0]
        single = gbo[gbo.task == task].iloc[0]
        sense = 1 if task == "focus" else -1
        assert sense * opt.metric_tmatrix >= sense * single.metric_tmatrix - 1e-9 * abs(single.metric_tmatrix)
        assert opt.starts == table1.PRESETS["smoke"]["optimum_starts"]


def test_results_page_is_rendered_from_the_tidy_table(smoke):
    """``results.md`` is a function of ``table1.csv`` and ``results.json`` alone: no number in it
    can differ from the runs."""
    out, _ = smoke
    meta = json.loads((out / "results.json").read_text())
    assert meta["commit"] is None or len(meta["commit"]) == 40
    assert results_page(pd.read_csv(out / "table1.csv"), meta) == (out / "results.md").read_text()
    assert "## AEM-MPC against NODE-MPC, paired" in (out / "results.md").read_text()


def test_smoke_resume_reproduces_a_lost_run(smoke):
    out, df = smoke
    with pytest.raises(ValueError, match="--resume"):
        table1.main(["--smoke", "--out", str(out), "--workers", "1"])
    lost = out / "runs" / "P1_suppress_random_00.json"
    before = json.loads(lost.read_text())["row"]["metric"]
    lost.unlink()
    kept = out / "runs" / "P1_focus_random_00.json"  # a finished run is reused, not recomputed
    record = json.loads(kept.read_text())
    record["row"]["metric"] = -1.0
    kept.write_text(json.dumps(record))
    stale = out / "runs" / "P1_focus_aem_t0_00.json"  # a run made with another model file is redone
    record = json.loads(stale.read_text())
    record["row"]["model_sha256"] = "0" * 64
    stale.write_text(json.dumps(record))
    again = table1.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    pick = lambda task, m: again[(again.task == task) & (again.method == m)].iloc[0]  # noqa: E731
    assert pick("suppress", "random").metric == pytest.approx(before, rel=1e-6)  # the seeded run is reproduced
    assert pick("focus", "random").metric == -1.0
    assert (again[(again.task == "focus") & (again.method == "aem")].model_sha256 != "0" * 64).all()


@pytest.mark.parametrize(
    "flag, value, words",
    [
        ("--methods", "mpc", "valid methods"),
        ("--configs", "P3", "valid configurations"),
        ("--tasks", "hide", "valid tasks"),
        ("--stream", "holdout", "valid streams"),
    ],
)
def test_unknown_names_list_the_valid_ones(tmp_path, flag, value, words):
    with pytest.raises(ValueError, match=words):
        table1.main(["--smoke", "--out", str(tmp_path / "x"), flag, value])


def test_models_folder_is_checked(smoke, tmp_path):
    import shutil

    out, _ = smoke
    folder = tmp_path / "models"
    shutil.copytree(out / "models", folder)
    manifest = json.loads((folder / "MANIFEST.json").read_text())
    env_dt = manifest["models"]["P1/aem/seed0"]["dataset"]["dt"]
    found = load_models(folder, ["P1"], ["aem", "node"], image_size=16, dt=env_dt, training_seeds=2)
    assert set(found) == {("P1", "aem"), ("P1", "node")} and [k for k, _, _ in found[("P1", "aem")]] == [0, 1]
    with pytest.raises(FileNotFoundError, match=r"2 training seed\(s\) of P1/aem .*at least 3"):
        load_models(folder, ["P1"], ["aem"], image_size=16, dt=env_dt, training_seeds=3)
    with pytest.raises(ValueError, match="32 px"):
        load_models(folder, ["P1"], ["aem"], image_size=32, dt=env_dt)
    with pytest.raises(FileNotFoundError, match="of P2/aem"):
        load_models(folder, ["P2"], ["aem"], image_size=16, dt=env_dt)
    manifest["models"]["P2/aem/seed0"] = dict(manifest["models"]["P1/aem/seed0"], config="P2")  # a P1 model filed as P2
    (folder / "MANIFEST.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="configuration P1, not P2"):
        load_models(folder, ["P2"], ["aem"], image_size=16, dt=env_dt)
    with open(folder / "P1" / "aem-seed0.pt", "ab") as f:
        f.write(b"0")
    with pytest.raises(ValueError, match="SHA-256"):
        load_models(folder, ["P1"], ["aem"], image_size=16, dt=env_dt)


def test_models_that_saw_evaluation_layouts_are_refused(smoke):
    """A model trained on the evaluation's stream, on one of its layouts (cylinders relabelled or
    not), or on a dataset that records no stream, is refused with the file named."""
    from control.scenarios import get_configuration
    from learning.checkpoints import load_model

    out, _ = smoke
    path = out / "models" / "P1" / "aem-seed0.pt"
    model = load_model(path)
    cfg = get_configuration("P1")
    test = np.array([cfg.initial_state(i, "test") for i in range(12)])
    check_held_out(model, test, "test", str(path))  # a training-stream model on test layouts: accepted
    with pytest.raises(ValueError, match=r"aem-seed0.pt was trained on episodes of the 'train' stream"):
        check_held_out(model, test, "train", str(path))
    model.dataset_layouts = np.vstack([model.dataset_layouts, test[5] + 1e-10])
    with pytest.raises(ValueError, match=r"aem-seed0.pt was trained on the initial layouts of evaluation runs \[5\]"):
        check_held_out(model, test, "test", str(path))
    model.dataset_layouts = None
    with pytest.raises(ValueError, match="aem-seed0.pt was trained on a dataset written before"):
        check_held_out(model, test, "test", str(path))
    p2 = get_configuration("P2")
    d = p2.initial_state(3, "test")
    swapped = np.concatenate([d[2:], d[:2]])  # the same layout, its two cylinders relabelled
    assert p2.closest_distance(d[None], swapped[None])[0] == 0.0


def _synthetic(aem_over_node=0.5, noise=0.0, seeds=3, runs=6):
    rng = np.random.default_rng(1)
    rows = []
    for task, ref in (
        ("suppress", dict(random=10.0, gbo=1.0, optimum=0.9)),
        ("focus", dict(random=1.0, gbo=5.0, optimum=6.0)),
    ):
        for r in range(runs):
            base = 4.0 * (1 + 0.2 * r)
            for k in range(seeds):
                node = base * (1 + 0.1 * k)
                aem = aem_over_node * node * (1 + noise * rng.standard_normal())
                rows += [
                    dict(config="P2", task=task, method="node", training_seed=k, seed=r, metric=node),
                    dict(config="P2", task=task, method="aem", training_seed=k, seed=r, metric=aem),
                ]
            rows += [
                dict(config="P2", task=task, method=m, training_seed=None, seed=r, metric=v * (1 + 0.1 * r))
                for m, v in ref.items()
                if m != "optimum"
            ]
        rows.append(dict(config="P2", task=task, method="optimum", training_seed=None, seed=0, metric=ref["optimum"]))
    return pd.DataFrame(rows)


def test_summary_spread_over_training_seeds_and_ratios():
    df = _synthetic()
    s = summarize(df).set_index(["task", "method"])
    node = df[(df.task == "suppress") & (df.method == "node")]
    per_seed = node.groupby("training_seed").metric.mean()
    assert s.loc[("suppress", "node"), "training_seeds"] == 3 and s.loc[("suppress", "node"), "runs"] == 6
    assert s.loc[("suppress", "node"), "seed_std"] == pytest.approx(per_seed.std(ddof=1))
    assert s.loc[("suppress", "node"), "seed_min"] == pytest.approx(per_seed.min())
    assert s.loc[("suppress", "aem"), "to_optimum"] == pytest.approx(node.metric.mean() * 0.5 / 0.9)
    assert np.isnan(s.loc[("suppress", "random"), "seed_std"]) and s.loc[("suppress", "random"), "training_seeds"] == 0


def test_paired_comparison_and_goals_by_hand():
    """AEM at exactly half of NODE in every pair: the paired ratio is 0.5 for every seed and every
    resample (an interval of zero width): better for suppression, worse for focusing."""
    c = compare(_synthetic(0.5)).set_index("task")
    assert c.loc["suppress", "ratio"] == pytest.approx(0.5) and c.loc["suppress", "high"] == pytest.approx(0.5)
    assert c.loc["suppress", "verdict"] == "better" and c.loc["focus", "verdict"] == "worse"
    assert compare(_synthetic(1.0, noise=0.3)).verdict.eq("indistinguishable").all()
    g = goal_table(_synthetic(0.5)).set_index(["task", "goal"])
    assert g.loc[("suppress", "AEM < NODE"), "result"] == "met"
    assert g.loc[("focus", "AEM > NODE"), "result"] == "missed"
    # AEM / single-start GBO, paired on runs: AEM = 2 (1 + 0.2 r)(1 + 0.1 k), GBO = 1 + 0.1 r
    df = _synthetic(0.5)
    aem = df[(df.task == "suppress") & (df.method == "aem")].metric.mean()
    gbo = df[(df.task == "suppress") & (df.method == "gbo")].metric.mean()
    row = g.loc[("suppress", "AEM <= 1.15 x GBO (single start)")]
    assert row.ratio == pytest.approx(aem / gbo) and row.ratio > 1.15 and row.low > 1.15
    assert row.result == "missed"
    assert g.loc[("suppress", "AEM vs the GBO optimum"), "result"] == ""  # reported, no goal
    assert "**missed**" in goals(df)


def test_a_missing_reference_method_is_not_a_missed_goal():
    rows = pd.DataFrame(
        [dict(config="P1", task="suppress", method=m, seed=0, metric=v) for m, v in (("aem", 1.0), ("random", 3.0))]
    )
    table = goal_table(rows).set_index("goal")
    assert table.loc["AEM < random", "result"] == "met"
    assert table.loc["AEM < NODE", "result"] == "no runs"
    assert "**missed**" not in goals(rows) and "no runs of gbo" in goals(rows)


def _seed_dominated_pairs(rng):
    """(a, b), each (3 training seeds, 12 layouts), with a known ratio of means 2.0 and a spread
    that is mostly the training seeds' (3 seeds shift each model's mean, 12 layouts shift both)."""
    seed_a, seed_b = rng.normal(0, 0.1, (3, 1)), rng.normal(0, 0.1, (3, 1))
    layout = rng.normal(0, 0.3, (1, 12))
    a = 2.0 * (1 + seed_a + layout + rng.normal(0, 0.05, (3, 12)))
    b = 1.0 * (1 + seed_b + layout + rng.normal(0, 0.05, (3, 12)))
    return a, b


def test_interval_covers_the_true_ratio():
    """Over 200 repetitions of seed-dominated data the 95 % interval covers the known ratio in
    88-100 % of them (the binomial 99 % range of a 95 % interval is 89-99 %)."""
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(200):
        a, b = _seed_dominated_pairs(rng)
        iv = ratio_interval(a, b, resamples=1000, seed=int(rng.integers(1 << 30)))
        hits += iv.low <= 2.0 <= iv.high
    assert 0.88 <= hits / 200 <= 1.0


def test_the_plain_two_stage_bootstrap_undercovers_with_three_seeds():
    """Why ``ratio_interval`` takes the seeds by Student's t: on the same data the plain two-stage
    bootstrap's 95 % percentile interval (resample the 3 seeds, then the 12 layouts, paired) covers
    the known ratio in 146 of 200 repetitions (73 %), far below the binomial 99 % floor of 89 %."""
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(200):
        a, b = _seed_dominated_pairs(rng)
        boot = np.random.default_rng(int(rng.integers(1 << 30)))
        s, r = boot.integers(0, 3, (1000, 3)), boot.integers(0, 12, (1000, 12))
        ratio = a[s[:, :, None], r[:, None, :]].mean((1, 2)) / b[s[:, :, None], r[:, None, :]].mean((1, 2))
        low, high = np.percentile(ratio, [2.5, 97.5])
        hits += low <= 2.0 <= high
    assert hits / 200 < 0.85


def test_interval_bad_input():
    with pytest.raises(ValueError, match="non-finite"):
        ratio_interval(np.array([1.0, np.nan]), 1.0)
    with pytest.raises(ValueError, match="paired"):
        ratio_interval(np.ones((3, 4)), np.ones(5))
    with pytest.raises(ValueError, match="positive means"):
        ratio_interval(np.zeros((3, 4)), 1.0)
    with pytest.raises(ValueError, match="valid comparisons"):
        classify(ratio_interval(np.ones(4), 1.0), 1.0, "~")


def test_shipped_checkpoints_match_their_manifest():
    """The quick table's models: the protocol's number of training seeds per configuration and
    model, each present, unchanged (SHA-256), trained on its own training-stream dataset of the
    quick preset, held out from the protocol's 12 test layouts, and NODE within 10 % of the AEM's
    parameter count; each joined with its configuration's descent set."""
    import control
    from control.scenarios import get_configuration

    cfg = table1.PRESETS["quick"]
    dt = control.make_env("P1", "suppress", points_per_wavelength=cfg["ppw"], image_size=cfg["image_size"]).grid.dt
    layouts = {c: np.array([get_configuration(c).initial_state(i, "test") for i in range(12)]) for c in cfg["configs"]}
    found = load_models(
        SHIPPED / "quick",
        cfg["configs"],
        ["aem", "node"],
        image_size=cfg["image_size"],
        dt=dt,
        training_seeds=cfg["training_seeds"],
        layouts=layouts,
    )
    manifest = json.loads((SHIPPED / "quick" / "MANIFEST.json").read_text())["models"]
    for config in cfg["configs"]:
        for k in range(cfg["training_seeds"]):
            a, n = manifest[f"{config}/aem/seed{k}"], manifest[f"{config}/node/seed{k}"]
            assert abs(n["parameters"] - a["parameters"]) <= 0.1 * a["parameters"]
            assert a["dataset"]["episodes"] == cfg["data"]["episodes"] and a["dataset"]["stream"] == "train"
            assert a["dataset"]["seed"] == n["dataset"]["seed"] == k == a["training"]["seed"]
            for e in (a, n):  # the recipe of the preset: data policy, sensor images, loss
                assert e["dataset"]["policy"] == cfg["data"]["policy"]
                assert e["dataset"]["image_size"] == cfg["image_size"]
                assert e["training"]["log_weight"] == cfg["training"]["log_weight"]
                (joined,) = e["joined"]  # the configuration's shared descent set, the same for every seed
                descent = cfg["data"]["descent"]
                assert joined["policy"] == "descent" and joined["stream"] == "train"
                assert (joined["episodes"], joined["seed"]) == (descent["episodes"], descent["seed"])
                assert joined["policy_options"] == dict(chains=descent["chains"], tasks=descent["tasks"])
    assert len(found) == 2 * len(cfg["configs"])
    from learning.checkpoints import load_model
    from learning.model import DEFAULT_ROBOT_ENCODER, LATEST_ARCHITECTURE

    for models in found.values():  # trained with today's default encoder (the docs' numbers are theirs)
        assert len(models) == cfg["training_seeds"]
        assert all(load_model(path).robot_encoder == DEFAULT_ROBOT_ENCODER for _, path, _ in models)
        assert all(load_model(path).architecture == LATEST_ARCHITECTURE for _, path, _ in models)


def test_resume_with_other_settings_is_refused(smoke):
    out, _ = smoke
    config = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text(json.dumps(dict(config, ppw=20.0)))
    try:
        with pytest.raises(ValueError, match="ppw: 20.0 there"):
            table1.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    finally:
        (out / "config.json").write_text(json.dumps(config))


def test_runs_on_a_dask_cluster_match_the_local_ones(smoke, tmp_path):
    """``--scheduler``: the same run function on a Dask cluster (here in-process) gives the same
    runs as the local execution (random and GBO runs of the smoke table, re-run there)."""
    distributed = pytest.importorskip("distributed")
    out, df = smoke
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        again = table1.main(
            [
                "--smoke",
                "--out",
                str(tmp_path / "dask"),
                "--methods",
                "random",
                "gbo",
                "--scheduler",
                c.scheduler_address,
            ]
        )
    for _, row in again.iterrows():
        local = df[(df.task == row.task) & (df.method == row.method)].metric.iloc[0]
        assert row.metric == pytest.approx(local, rel=1e-6)


def test_smoke_report_embeds_the_animation_and_renders(smoke, browser):
    """The table's own ``report.html``: the goals, every CSV and figure, and the control animation
    (a GIF) decoded by the browser."""
    from browser_checks import assert_shows_the_folder, open_page

    out, _ = smoke
    page = (out / "report.html").read_text()
    assert 'data-file="control.gif"' in page and "data:image/gif;base64," in page and 'data-csv="goals.csv"' in page
    assert_shows_the_folder(open_page(browser, out / "report.html"), out)
