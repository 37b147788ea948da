"""The comparison study (issue 6): wiring at its smoke size, resume, bad input, models folders,
the report's arithmetic, and the shipped checkpoints."""

import json

import pandas as pd
import pytest

from studies import table1
from studies.models import SHIPPED, load_models
from studies.table1_report import goals, summarize


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("t1") / "table1"
    df = table1.main(["--smoke", "--out", str(out), "--workers", "1"])
    return out, df


def test_smoke_wiring(smoke):
    out, df = smoke
    assert {"config", "task", "method", "seed", "metric", "plan_s_per_action"} <= set(df.columns)
    assert set(df.method) == set(table1.METHODS) and set(df.task) == set(table1.TASK_NAMES)
    assert len(df) == 8 and df.metric.notna().all() and (df.metric >= 0).all()
    for name in ("table1.md", "table1.tex", "goals.md", "summary.csv", "fig4.png", "timeseries.png", "control.gif",
                 "models/MANIFEST.json", "models/P1/aem.pt", "timings.csv"):
        assert (out / name).stat().st_size > 0
    # every method starts run 0 from the same seeded layout (GBO optimizes from it, then holds its optimum)
    gbo = df[df.method == "gbo"]
    assert gbo.metric_tmatrix.notna().all()
    for task in table1.TASK_NAMES:
        starts = {m: json.loads((out / "runs" / f"P1_{task}_{m}_00.json").read_text())["states"][0]
                  for m in ("random", "node", "aem")}
        assert starts["random"] == starts["node"] == starts["aem"]
        start = [float(v) for v in gbo[gbo.task == task].gbo_start.iloc[0].split()]
        assert start == pytest.approx(starts["random"], abs=1e-5)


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
    stale = out / "runs" / "P1_focus_aem_00.json"  # a run made with another model file is redone
    record = json.loads(stale.read_text())
    record["row"]["model_sha256"] = "0" * 64
    stale.write_text(json.dumps(record))
    again = table1.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    pick = lambda task, m: again[(again.task == task) & (again.method == m)].iloc[0]  # noqa: E731
    assert pick("suppress", "random").metric == pytest.approx(before, rel=1e-6)  # the seeded run is reproduced
    assert pick("focus", "random").metric == -1.0
    assert pick("focus", "aem").model_sha256 != "0" * 64


@pytest.mark.parametrize("flag, value, words", [("--methods", "mpc", "valid methods"),
                                                ("--configs", "P3", "valid configurations"),
                                                ("--tasks", "hide", "valid tasks")])
def test_unknown_names_list_the_valid_ones(tmp_path, flag, value, words):
    with pytest.raises(ValueError, match=words):
        table1.main(["--smoke", "--out", str(tmp_path / "x"), flag, value])


def test_models_folder_is_checked(smoke, tmp_path):
    import shutil

    out, _ = smoke
    folder = tmp_path / "models"
    shutil.copytree(out / "models", folder)
    env_dt = json.loads((folder / "MANIFEST.json").read_text())["models"]["P1/aem"]["dataset"]["dt"]
    assert set(load_models(folder, ["P1"], ["aem", "node"], image_size=16, dt=env_dt)) == {("P1", "aem"), ("P1", "node")}
    with pytest.raises(ValueError, match="32 px"):
        load_models(folder, ["P1"], ["aem"], image_size=32, dt=env_dt)
    with pytest.raises(FileNotFoundError, match="P2/aem"):
        load_models(folder, ["P2"], ["aem"], image_size=16, dt=env_dt)
    manifest = json.loads((folder / "MANIFEST.json").read_text())
    manifest["models"]["P2/aem"] = dict(manifest["models"]["P1/aem"])  # a P1 checkpoint filed as P2
    (folder / "MANIFEST.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="configuration P1, not P2"):
        load_models(folder, ["P2"], ["aem"], image_size=16, dt=env_dt)
    with open(folder / "P1" / "aem.pt", "ab") as f:
        f.write(b"0")
    with pytest.raises(ValueError, match="SHA-256"):
        load_models(folder, ["P1"], ["aem"], image_size=16, dt=env_dt)


def test_summary_ratios_and_goals():
    rows = []
    for task, vals in (("suppress", dict(random=10.0, node=6.0, aem=2.2, gbo=2.0)),
                       ("focus", dict(random=1.0, node=2.0, aem=3.5, gbo=5.0))):
        for m, v in vals.items():
            rows += [dict(config="P2", task=task, method=m, seed=s, metric=v * (1 + 0.1 * (s - 0.5))) for s in (0, 1)]
    s = summarize(pd.DataFrame(rows))
    r = s.set_index(["task", "method"])
    assert r.loc[("suppress", "aem"), "to_gbo"] == pytest.approx(1.1)
    assert r.loc[("focus", "aem"), "to_random"] == pytest.approx(3.5)
    assert r.loc[("focus", "gbo"), "std"] == pytest.approx(0.25)  # population std of 5 (1 -+ 0.05)
    text = goals(s)
    assert "**no**" not in text and text.count("| yes |") == 5
    worse = pd.DataFrame(rows)
    worse.loc[(worse.task == "suppress") & (worse.method == "aem"), "metric"] = 2.6  # 1.3 x GBO
    assert goals(summarize(worse)).count("**no**") == 1


def test_shipped_checkpoints_match_their_manifest():
    """The quick table's models: present, unchanged (SHA-256), of the quick preset's data, and
    NODE within 10 % of the AEM's parameter count (issue 5)."""
    import control

    cfg = table1.PRESETS["quick"]
    dt = control.make_env("P1", "suppress", points_per_wavelength=cfg["ppw"], image_size=cfg["image_size"]).grid.dt
    paths = load_models(SHIPPED / "quick", cfg["configs"], ["aem", "node"], image_size=cfg["image_size"], dt=dt)
    manifest = json.loads((SHIPPED / "quick" / "MANIFEST.json").read_text())["models"]
    for config in cfg["configs"]:
        a, n = manifest[f"{config}/aem"]["parameters"], manifest[f"{config}/node"]["parameters"]
        assert abs(n - a) <= 0.1 * a
        assert manifest[f"{config}/aem"]["dataset"]["episodes"] == cfg["data"]["episodes"]
    assert len(paths) == 2 * len(cfg["configs"])
    from learning.model import DEFAULT_ROBOT_ENCODER
    from learning.train import load_model

    for path, _ in paths.values():  # trained with today's default encoder (the README's numbers are theirs)
        assert load_model(path).robot_encoder == DEFAULT_ROBOT_ENCODER


def test_resume_with_other_settings_is_refused(smoke):
    out, _ = smoke
    config = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text(json.dumps(dict(config, ppw=20.0)))
    try:
        with pytest.raises(ValueError, match="ppw: 20.0 there"):
            table1.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    finally:
        (out / "config.json").write_text(json.dumps(config))


def test_a_missing_reference_method_is_not_a_missed_goal():
    rows = [dict(config="P1", task="suppress", method=m, seed=0, metric=v) for m, v in (("aem", 1.0), ("random", 3.0))]
    text = goals(summarize(pd.DataFrame(rows)))
    assert "**no**" not in text and "no gbo runs" in text and text.count("| yes |") == 1


def test_runs_on_a_dask_cluster_match_the_local_ones(smoke, tmp_path):
    """``--scheduler``: the same run function on a Dask cluster (here in-process) gives the same
    runs as the local execution (random and GBO runs of the smoke table, re-run there)."""
    distributed = pytest.importorskip("distributed")
    out, df = smoke
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        again = table1.main(["--smoke", "--out", str(tmp_path / "dask"), "--methods", "random", "gbo",
                             "--scheduler", c.scheduler_address])
    for _, row in again.iterrows():
        local = df[(df.task == row.task) & (df.method == row.method)].metric.iloc[0]
        assert row.metric == pytest.approx(local, rel=1e-6)
