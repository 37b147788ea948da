"""The reference optimum study (many GBO starts, seeded layouts), the table reading it, and the
re-basing of a published table's optimum rows."""

import json

import numpy as np
import pandas as pd
import pytest

from studies import optimum, table1
from studies.report import render


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    root = tmp_path_factory.mktemp("opt")
    first = optimum.main(["--smoke", "--out", str(root / "plain"), "--workers", "1"])
    # seed the next run with a layout the first did not start from: the best layout of the plain run
    seeds = first[["config", "task", "state"]]
    seeds.to_csv(root / "seeds.csv", index=False)
    seeded = optimum.main(
        ["--smoke", "--out", str(root / "seeded"), "--workers", "1", "--seed-layouts", str(root / "seeds.csv")]
    )
    return root, first, seeded


def test_the_reference_is_the_best_start_and_counts_its_basin(reference):
    root, first, seeded = reference
    starts = pd.read_csv(root / "plain" / "starts.csv")
    assert len(starts) == 2 * optimum.PRESETS["smoke"]["starts"]
    for row in first.itertuples():
        g = starts[starts.task == row.task]
        best = g.metric_tmatrix.min() if row.task == "suppress" else g.metric_tmatrix.max()
        assert row.metric_tmatrix == best
        close = (np.abs(g.metric_tmatrix - best) <= 0.05 * abs(best)).sum()
        assert row.within_5pct == close >= 1
        sense = 1 if row.task == "focus" else -1
        assert sense * row.first_best_tmatrix <= sense * row.metric_tmatrix  # the first starts are a subset
    # a seeded start from the optimum stays there: SLSQP at a KKT point does not move off it
    for row in seeded.itertuples():
        assert row.seeded == 1 and row.starts == optimum.PRESETS["smoke"]["starts"] + 1
        sense = 1 if row.task == "focus" else -1
        plain = first[first.task == row.task].iloc[0]
        assert sense * row.metric_tmatrix >= sense * plain.metric_tmatrix - 1e-9 * abs(plain.metric_tmatrix)
    assert (root / "plain" / "starts.png").stat().st_size > 0
    assert render(root / "plain") == (root / "plain" / "results.md").read_text()
    assert "hold out starts, not answers" in (root / "plain" / "results.md").read_text()


def test_a_lost_start_is_rerun_identically(reference):
    root, first, _ = reference
    lost = sorted((root / "plain" / "runs").glob("*.json"))[0]
    before = json.loads(lost.read_text())
    lost.unlink()
    again = optimum.main(["--smoke", "--out", str(root / "plain"), "--workers", "1", "--resume"])
    after = json.loads(lost.read_text())
    assert after["metric_tmatrix"] == before["metric_tmatrix"] and after["state"] == before["state"]
    pd.testing.assert_frame_equal(again.drop(columns="metric_fdtd"), first.drop(columns="metric_fdtd"))


def test_bad_seed_layouts_and_settings_are_refused(tmp_path):
    pd.DataFrame(dict(config=["P1"], state=["0 0"])).to_csv(tmp_path / "a.csv", index=False)
    with pytest.raises(ValueError, match=r"lacks the columns \['task'\]"):
        optimum.main(["--smoke", "--out", str(tmp_path / "x"), "--seed-layouts", str(tmp_path / "a.csv")])
    pd.DataFrame(dict(config=["P1"], task=["focus"], state=["-10 0"])).to_csv(tmp_path / "b.csv", index=False)
    with pytest.raises(ValueError, match="infeasible"):
        optimum.main(["--smoke", "--out", str(tmp_path / "x"), "--seed-layouts", str(tmp_path / "b.csv")])
    pd.DataFrame(dict(config=["P1"], task=["focus"], state=["1 2 3"])).to_csv(tmp_path / "c.csv", index=False)
    with pytest.raises(ValueError, match="2 expected"):
        optimum.main(["--smoke", "--out", str(tmp_path / "x"), "--seed-layouts", str(tmp_path / "c.csv")])
    with pytest.raises(ValueError, match="at least the first 2"):
        optimum.main(["--smoke", "--out", str(tmp_path / "x"), "--starts", "1"])
    with pytest.raises(ValueError, match="valid configurations"):
        optimum.main(["--smoke", "--out", str(tmp_path / "x"), "--configs", "P3"])


def test_the_table_holds_the_reference_and_rebases_a_published_table(reference, tmp_path):
    root, first, _ = reference
    ref = str(root / "plain" / "optima.csv")
    args = ["--smoke", "--workers", "1", "--methods", "random", "gbo", "optimum"]
    old = table1.main([*args, "--out", str(tmp_path / "old")])  # its optimum: the best of 2 starts here
    df = table1.main([*args, "--out", str(tmp_path / "new"), "--optimum-reference", ref])
    for row in first.itertuples():
        opt = df[(df.method == "optimum") & (df.task == row.task)].iloc[0]
        assert opt.state == row.state and opt.metric_tmatrix == row.metric_tmatrix
        assert opt.within_5pct == row.within_5pct
    page = (tmp_path / "new" / "results.md").read_text()
    assert "hold out starts, not answers" in page and "optima.csv" in page
    assert "not answers" not in (tmp_path / "old" / "results.md").read_text()  # a page without a reference
    rebased = table1.main(
        ["--smoke", "--out", str(tmp_path / "re"), "--rebase", str(tmp_path / "old"), "--optimum-reference", ref]
    )
    keep = ["config", "task", "method", "seed", "metric"]
    pd.testing.assert_frame_equal(  # every run but the optimum's is the original
        rebased[rebased.method != "optimum"][keep].reset_index(drop=True),
        old[old.method != "optimum"][keep].reset_index(drop=True),
    )
    pd.testing.assert_frame_equal(  # and the optimum rows are the reference's, measured as the table measures
        rebased[rebased.method == "optimum"][keep].reset_index(drop=True),
        df[df.method == "optimum"][keep].reset_index(drop=True),
    )
    assert render(tmp_path / "re") == (tmp_path / "re" / "results.md").read_text()
    assert "Re-based by" in (tmp_path / "re" / "results.md").read_text()
    assert (tmp_path / "re" / "ratios.png").stat().st_size > 0  # its one figure: no time series were kept


def test_a_reference_without_the_cell_is_refused_before_any_run(reference, tmp_path):
    root, first, _ = reference
    first[first.task == "focus"].to_csv(tmp_path / "focus_only.csv", index=False)
    with pytest.raises(ValueError, match="holds 0 rows of P1 suppress"):
        table1.main(["--smoke", "--out", str(tmp_path / "x"), "--optimum-reference", str(tmp_path / "focus_only.csv")])
    assert not (tmp_path / "x").exists()
    with pytest.raises(ValueError, match="pass --optimum-reference"):
        table1.main(["--smoke", "--out", str(tmp_path / "y"), "--rebase", str(tmp_path), "--optimum-reference", "none"])


def test_a_seeded_start_is_rerun_when_its_seed_file_names_another_layout(reference, tmp_path):
    root, _, _ = reference
    pd.DataFrame(dict(config=["P1", "P1"], task=["focus", "suppress"], state=["0.0 5.0", "0.0 5.0"])).to_csv(
        tmp_path / "other.csv", index=False
    )
    optimum.main(
        [
            "--smoke",
            "--out",
            str(root / "seeded"),
            "--workers",
            "1",
            "--resume",
            "--seed-layouts",
            str(tmp_path / "other.csv"),
        ]
    )
    starts = pd.read_csv(root / "seeded" / "starts.csv")
    assert (starts[starts.kind == "seeded"].initial_state == "0.0 5.0").all()  # not the cached runs of before


def test_a_table_resumed_with_a_rewritten_reference_is_refused(reference, tmp_path):
    root, first, _ = reference
    ref = tmp_path / "optima.csv"
    first.to_csv(ref, index=False)
    args = [
        "--smoke",
        "--workers",
        "1",
        "--methods",
        "random",
        "optimum",
        "--out",
        str(tmp_path / "t"),
        "--optimum-reference",
        str(ref),
    ]
    table1.main(args)
    first.assign(metric_tmatrix=first.metric_tmatrix * 0.5).to_csv(ref, index=False)  # the same path, rewritten
    with pytest.raises(ValueError, match="other settings"):
        table1.main([*args, "--resume"])
