"""Each study's wiring, at its --smoke size."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from studies import __main__ as cli
from studies import demo
from studies.report import render


def test_demo_smoke(tmp_path):
    out = tmp_path / "demo"
    table = demo.main(["--smoke", "--out", str(out)])
    assert len(table) == 4 and (out / "fields.png").stat().st_size > 0
    assert json.loads((out / "config.json").read_text())["preset"] == "smoke"
    summary = pd.read_csv(out / "summary.csv")
    energy = summary.set_index("quantity").loc["E_sc = (1/2) int_fluid |P_sc|^2 dA", "value"]
    assert energy > 0
    with pytest.raises(ValueError, match="already holds results"):
        demo.main(["--smoke", "--out", str(out)])
    demo.main(["--smoke", "--out", str(out), "--resume"])


def test_unknown_study_is_refused(capsys):
    assert cli.main(["nonesuch", "--out", "x"]) == 2
    assert (
        "valid studies are ['ablation', 'active_rounds', 'broadband', 'crossval', 'data_reach', 'demo', 'gbo', "
        "'generalization', 'goal_search', 'landscape', 'lens', 'optimum', 'prediction', 'shapes', 'shapes_design', "
        "'table1', 'truncation']" in capsys.readouterr().err
    )


def test_crossval_smoke(tmp_path):
    from studies import crossval

    table = crossval.main(["--smoke", "--out", str(tmp_path / "cv")])
    assert set(["config", "task", "method", "seed", "metric"]) <= set(table.columns)
    fields = table[table.quantity == "scattered field rel. L2"]
    # a circle and a shape (rigid ellipse) at 10 points per wavelength: a few per cent
    assert len(fields) == 2 and ((fields.metric > 0) & (fields.metric < 0.1)).all()
    assert (tmp_path / "cv" / "fields.png").stat().st_size > 0
    assert (tmp_path / "cv" / "convergence.csv").exists()
    assert render(tmp_path / "cv") == (tmp_path / "cv" / "results.md").read_text()
    assert "| one penetrable | scattered field rel. L2 |" in render(tmp_path / "cv")
    assert "| rigid ellipse | scattered field rel. L2 |" in render(tmp_path / "cv")


def test_gbo_smoke(tmp_path):
    """Wiring of the GBO study at its smoke size (P1, 2 starts, 5 random layouts, FDTD at 8 ppw),
    and its resume: an interrupted run keeps its finished cells."""
    from studies import gbo

    out = tmp_path / "gbo"
    summary = gbo.main(["--smoke", "--out", str(out), "--jobs", "1"])
    assert list(summary.task) == ["suppress", "focus"] and summary.gbo_beats_random.all()
    # even at 8 points per wavelength the FDTD agrees with the T-matrix within 5 %
    assert (summary.agreement_pct < 5.0).all()
    runs = pd.read_csv(out / "gbo.csv")
    assert {"config", "task", "method", "seed", "metric"} <= set(runs.columns)
    assert set(runs.method) == {"gbo", "random_layout"}
    for name in ("layouts.png", "metrics.png", "convergence.png", "summary.md"):
        assert (out / name).stat().st_size > 0
    assert render(out) == (out / "results.md").read_text() and "| P1 | focus |" in render(out)
    (out / "parts" / "P1_focus.csv").unlink()  # as if interrupted during the second cell
    again = gbo.main(["--smoke", "--out", str(out), "--resume", "--jobs", "1"])
    assert again.gbo_best.tolist() == pytest.approx(summary.gbo_best.tolist(), rel=1e-9)


def test_prediction_smoke(tmp_path):
    """Wiring of the prediction study (datasets, four models, rollouts, table, figure) at its
    smoke size; the numbers of a 2-batch training mean nothing, their shape does."""
    from studies import prediction

    out = tmp_path / "pred"
    with pytest.raises(ValueError, match="training seeds 0..1; got 2"):
        prediction.main(["--smoke", "--out", str(out), "--training-seed", "2"])
    with pytest.raises(ValueError, match="--horizon 0 / --burn-in 6: horizon must be a positive integer; got 0"):
        prediction.main(["--smoke", "--out", str(out), "--horizon", "0"])
    with pytest.raises(ValueError, match="--burn-in -1: burn_in must be >= 0 actions"):
        prediction.main(["--smoke", "--out", str(out), "--burn-in", "-1"])
    assert not out.exists()  # refused before anything was written
    # seed 1 alone (as a parallel process would), then the whole study resumes and takes it as it is
    assert prediction.main(["--smoke", "--out", str(out), "--workers", "1", "--training-seed", "1", "--resume"]).empty
    best = (out / "models" / "aem" / "seed1" / "best.pt").stat().st_mtime_ns
    table = prediction.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    assert (out / "models" / "aem" / "seed1" / "best.pt").stat().st_mtime_ns == best
    assert {"config", "task", "method", "seed", "metric"} <= set(table.columns)
    assert set(table.method) == {"aem", "aem_nolayers", "aem_nopml", "node"} and (table.task == "predict").all()
    assert (table.metric > 0).all() and table.metric.notna().all()
    # every training seed is evaluated on the same held-out episodes
    assert table.groupby(["method", "training_seed"]).seed.apply(frozenset).nunique() == 1
    assert set(table.training_seed) == {0, 1}
    for name in (
        "prediction.png",
        "summary.md",
        "timings.csv",
        "models/aem/seed1/best.pt",
        "models/node/seed0/loss.png",
    ):
        assert (out / name).stat().st_size > 0
    page = render(out)
    assert page == (out / "results.md").read_text() and "| AEM (no PML) |" in page and "| 2 x 1 |" in page
    assert "AEM error at most 10 %" in page and "NODE at least 5x the AEM's error" in page
    assert "| AEM (no layers, interior damping kept) |" in page and "AEM without its learned layers" in page
    # the held-out episodes come from the test stream, each training seed's from its own family of the training stream
    assert json.loads((out / "data" / "test" / "dataset.json").read_text())["stream"] == "test"
    specs = [json.loads((out / "data" / "train" / f"seed{k}" / "dataset.json").read_text()) for k in (0, 1)]
    assert [s["stream"] for s in specs] == ["train", "train"] and specs[0]["seed"] != specs[1]["seed"]


def test_landscape_smoke(tmp_path):
    """The steady-landscape study on the shipped P1 models: one row per task and model, the true
    values positive, correlations within [-1, 1], and the true value at the predicted best among
    the sampled ones."""
    from studies import landscape

    df = landscape.main(["--smoke", "--out", str(tmp_path / "land")])
    seeds = len(df.training_seed.unique())
    assert seeds >= 3  # every shipped training seed
    assert len(df) == 4 * seeds and set(df.model) == {"aem", "node"} and set(df.task) == {"suppress", "focus"}
    assert (df.true_median > 0).all() and df.spearman.dropna().between(-1, 1).all()
    assert (tmp_path / "land" / "landscape.png").stat().st_size > 0
    assert "landscape.csv" in (tmp_path / "land" / "report.html").read_text()  # the study's HTML report
    assert render(tmp_path / "land") == (tmp_path / "land" / "results.md").read_text()


def test_goal_search_smoke(tmp_path):
    """The goal-search diagnosis on the shipped P1 models: one search row per task, model, training seed
    and start layout, one ranking row per task, model and seed; no uniform layout beats the reference
    optimum of suppression (the best of many GBO starts) and none out-focuses it; the page renders from
    its files and names no folder of the machine."""
    from studies import goal_search

    out = tmp_path / "gs"
    search = goal_search.main(["--smoke", "--out", str(out), "--workers", "1"])
    ranking = pd.read_csv(out / "ranking.csv")
    seeds = search.training_seed.nunique()
    assert seeds >= 3 and len(search) == 2 * 2 * seeds * goal_search.PRESETS["smoke"]["layouts"]
    assert len(ranking) == 2 * 2 * seeds and (ranking.samples == goal_search.PRESETS["smoke"]["ranking"]).all()
    assert (ranking.true_better_than_opt == 0).all()  # the truth ranks the reference first
    sup, foc = ranking[ranking.task == "suppress"], ranking[ranking.task == "focus"]
    assert (sup.true_best_over_opt >= 1).all() and (foc.true_best_over_opt <= 1).all()
    assert ranking.pred_better_than_opt.between(0, 1).all()
    assert (search[["true_over_opt", "start_over_opt", "pred_over_true"]] > 0).all().all()
    assert (search.moves >= 0).all() and (search.moves <= goal_search.PRESETS["smoke"]["searches"]).all()
    command = json.loads((out / "results.json").read_text())["command"].split()
    assert render(out) == (out / "results.md").read_text()
    assert not Path(command[command.index("--out") + 1]).is_absolute()  # no folder of the machine in the page


def test_active_rounds_smoke(tmp_path):
    """One active round of a shipped P1 model: its own data generated again from its manifest entry
    (the first episode of each of its datasets), a goal-path round from the model, the fine-tuning and
    its control started from the base model's weights, and every variant scored from the same
    validation layouts."""
    import torch

    from studies import active_rounds

    out = tmp_path / "ar"
    scores = active_rounds.main(["--smoke", "--out", str(out), "--workers", "1"])
    assert set(scores.variant) == {"base", "active1", "same_data1"} and set(scores.task) == {"suppress", "focus"}
    assert (scores.true_over_opt > 0).all()
    entry = json.loads((active_rounds.SHIPPED / "quick" / "MANIFEST.json").read_text())["models"]["P1/aem/seed0"]
    for spec in [entry["dataset"], *entry.get("joined", [])]:
        mine = json.loads((active_rounds._own_folder(out, spec) / "dataset.json").read_text())
        assert mine["episodes"] == 1 and all(mine[k] == spec[k] for k in ("config", "seed", "policy", "stream", "dt"))
    round1 = json.loads((out / "data" / "P1" / "aem" / "seed0" / "round1" / "dataset.json").read_text())
    assert round1["policy"] == "goal_path" and round1["seed"] == 2100 and round1["stream"] == "train"
    for label in ("active1", "same_data1"):
        config = json.loads((out / "training" / "P1" / "aem" / "seed0" / label / "config.json").read_text())
        assert config["init_from"].endswith("aem-seed0.pt") and config["epochs"] == 1
        assert len(config["data"]) == (3 if label == "active1" else 2)  # own sets (+ the round's)
    trained = torch.load(out / "training" / "P1" / "aem" / "seed0" / "active1" / "best.pt", weights_only=False)
    assert trained["model"] == "aem"
    assert render(out) == (out / "results.md").read_text()


def test_ablation_smoke(tmp_path):
    """The ablation at its smoke size: one row per variant, model and training seed (NODE only where
    the change applies), the rank-selected checkpoint one of the recipe's kept epochs, the
    validation episodes from the validation stream, and a resumed run rescoring nothing."""
    from studies import ablation

    out = tmp_path / "abl"
    df = ablation.main(["--smoke", "--out", str(out), "--workers", "1"])
    expected = {(v, m) for v in ablation.PRESETS["smoke"]["variants"] for m in ablation.get_variant(v).models}
    assert set(zip(df.variant, df.model)) == expected and len(df) == len(expected)
    assert (df.val_mse > 0).all() and df.spearman_focus.dropna().between(-1, 1).all()
    epochs = ablation.PRESETS["smoke"]["training"]["epochs"]
    assert df[df.variant == "rank_select"].epoch.between(1, epochs).all()
    # long windows: 3x the recipe's horizon, cold starts scored on the last recipe horizon only
    horizon = ablation.PRESETS["smoke"]["training"]["horizon"]
    for model in ("aem", "node"):
        run = json.loads((out / "training" / "P1" / "long_windows" / model / "seed0" / "config.json").read_text())
        assert (run["horizon"], run["burn_in"]) == (3 * horizon, 2 * horizon)
    with pytest.raises(ValueError, match="windows is the training windows' length in recipe horizons"):
        ablation.Variant("x", "x", windows=0)
    assert json.loads((out / "data" / "P1" / "validation" / "dataset.json").read_text())["stream"] == "validation"
    assert render(out) == (out / "results.md").read_text() and "| P1 | `no_layers` | AEM |" in render(out)
    again = ablation.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    pd.testing.assert_frame_equal(again, df)
    with pytest.raises(ValueError, match=r"unknown ablation variant 'nope'; valid variants are \["):
        ablation.main(["--smoke", "--out", str(tmp_path / "x"), "--variants", "recipe", "nope"])


def test_published_results_pages_render_from_their_files():
    """Every results page in the docs is what its study renders from the files beside it: no
    number in them is typed by hand or left behind by a rerun."""
    from pathlib import Path

    pages = sorted((Path(__file__).parents[1] / "docs" / "results").glob("*/results.md"))
    assert pages, "docs/results holds no results pages"
    for page in pages:
        assert render(page.parent) == page.read_text(), f"{page} differs from what its files render to"


def test_publish_refuses_a_folder_without_results(tmp_path, capsys):
    from studies.__main__ import main

    assert main(["publish", str(tmp_path), str(tmp_path / "dest")]) == 2
    assert "holds no study results page" in capsys.readouterr().err


class _Oracle:
    """A stand-in model whose steady prediction at rest is ``scale * truth(d)`` (+ ``shift``)."""

    name = "oracle"
    spec = {"frames": 1, "image_size": 4}

    def __init__(self, truth, scale=1.0, shift=0.0):
        self.truth, self.scale, self.shift = truth, scale, shift

    def predict(self, observation, robot_state, actions, t0=0.0, cold=False):
        v = self.scale * self.truth(np.asarray(robot_state)) + self.shift  # (B,)
        sig = np.repeat(v[:, None], 2 * np.shape(actions)[1], axis=1)
        return np.stack([sig, sig], 1)


@pytest.mark.parametrize("task", ["suppress", "focus"])
def test_landscape_rows_score_the_task_direction(task):
    """An exact model scores rank correlation 1, no error, and its best pick is the true best, in
    each task's sense; a reversed one picks the worst."""
    import control
    from studies.landscape import landscape_rows

    truth = lambda d: 1.0 + (d**2).sum(-1)  # noqa: E731
    layouts = control.GoalSearch().layouts(control.Robot("P1"), np.random.default_rng(0), 40)
    values = truth(layouts)
    row, pred = landscape_rows(_Oracle(truth), "P1", task, layouts, values)
    np.testing.assert_allclose(pred, values)
    assert row["spearman"] == pytest.approx(1.0) and row["median_relative_error"] == pytest.approx(0.0, abs=1e-12)
    best = values.min() if task == "suppress" else values.max()
    assert row["true_best"] == best and row["true_at_predicted_best"] == best
    row, _ = landscape_rows(_Oracle(truth, -1.0, 500.0), "P1", task, layouts, values)
    assert row["spearman"] == pytest.approx(-1.0)
    assert row["true_at_predicted_best"] == (values.max() if task == "suppress" else values.min())


def test_a_run_that_wrote_no_result_is_taken_by_a_plain_rerun(tmp_path):
    """A study that fails before its first result leaves config.json and versions.json only: a plain
    rerun takes the folder (nothing in it to lose); one result file makes it refuse without --resume."""
    from studies.report import prepare_output

    out = tmp_path / "run"
    prepare_output(out, {"preset": "smoke"})
    (out / "runs").mkdir()
    prepare_output(out, {"preset": "smoke"})  # no result yet: accepted
    (out / "runs" / "P1-suppress-0.json").write_text("{}")
    with pytest.raises(ValueError, match=r"already holds results \(runs/P1-suppress-0.json\)"):
        prepare_output(out, {"preset": "smoke"})
    prepare_output(out, {"preset": "smoke"}, resume=True)


@pytest.mark.slow
def test_the_module_door_runs_the_study_like_the_package_door(tmp_path):
    """``python -m studies.gbo`` hands over to ``python -m studies gbo``: its joblib workers find their
    functions in the study's module (once an AttributeError on ``__main__``)."""
    import subprocess
    import sys

    out = tmp_path / "gbo"
    done = subprocess.run(
        [sys.executable, "-m", "studies.gbo", "--smoke", "--out", str(out), "--jobs", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert (out / "results.md").exists() and (out / "gbo.csv").exists()


def test_broadband_smoke(tmp_path):
    """The broadband study at its smoke size: both parts written, the page rendered from them, and a
    resumed run that redoes neither."""
    from studies import broadband

    out = tmp_path / "bb"
    table = broadband.main(["--smoke", "--out", str(out), "--workers", "1"])
    assert len(table) == 7 and (table.transmission > 0).all()
    assert (out / "bandgap.png").stat().st_size > 0 and (out / "pulse.png").stat().st_size > 0
    summary = pd.read_csv(out / "pulse_summary.csv")
    assert summary.value.iloc[0] < 0.05  # even 12 points per wavelength agree to a few per cent
    stamp = (out / "pulse.csv").stat().st_mtime_ns
    broadband.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    assert (out / "pulse.csv").stat().st_mtime_ns == stamp
    assert render(out) == (out / "results.md").read_text()


def test_lens_smoke_and_resume(tmp_path):
    """The lens study at its smoke size beats its start; a run killed after its optimization's
    checkpoint resumes from the saved iterate instead of the start."""
    from studies import lens

    out = tmp_path / "lens"
    summary = lens.main(["--smoke", "--out", str(out), "--workers", "1"]).set_index("quantity").value
    start = summary[[q for q in summary.index if q.startswith("focal intensity, start")][0]]
    assert summary["focal intensity, design"] > start
    assert render(out) == (out / "results.md").read_text()
    # as if killed after the checkpoint: the later files gone, the checkpoint kept
    with np.load(out / "checkpoint.npz") as saved:
        saved_iteration = int(saved["iteration"])
    for name in ("radii.csv", "radii.md", "uniform.csv", "band.csv", "summary.csv", "results.json"):
        (out / name).unlink()
    lens.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    hist = pd.read_csv(out / "history.csv")
    assert hist.iteration.max() > saved_iteration  # continued past the saved iteration


def test_shapes_design_smoke_and_resume(tmp_path):
    """The C-shaped resonator study at its smoke size: every start's optimization raises its focal
    intensity (L-BFGS-B on exact gradients ascends), the design beats the unoptimized lattice and is
    the best of the starts, the page renders from the files; a run killed inside a start resumes
    from that start's checkpoint, keeping the finished ones."""
    from studies import shapes_design

    out = tmp_path / "shapes"
    summary = shapes_design.main(["--smoke", "--out", str(out), "--workers", "1"]).set_index("quantity").value
    starts = pd.read_csv(out / "starts.csv")
    assert len(starts) == 1 + shapes_design.PRESETS["smoke"]["starts"] and (starts.optimized > starts.initial).all()
    design = summary[[q for q in summary.index if q.startswith("focal intensity, design")][0]]
    assert design == starts.optimized.max() > summary["focal intensity, all angles 0"]
    assert render(out) == (out / "results.md").read_text()
    # the a-posteriori check only raises orders; where it kept the a-priori ones, the same solve
    orders = pd.read_csv(out / "orders.csv")
    assert set(orders.layout) == {"start", "best_random", "design"}
    assert (orders.checked_order >= orders.a_priori_order).all()
    assert (orders.relative_difference[orders.checked_order == orders.a_priori_order] < 1e-12).all()
    angles = pd.read_csv(out / "angles.csv")
    assert (np.abs(angles.design_rad) <= np.pi).all() and (angles.x_m.abs() <= 0.5).all()
    # as if killed inside the last start, after its checkpoint: its end and the later files gone
    last = out / "starts" / f"start_{len(starts) - 1}"
    (last / "done.json").unlink()
    for name in ("band.csv", "summary.csv", "results.json"):
        (out / name).unlink()
    with np.load(last / "checkpoint.npz") as saved:
        saved_iteration = int(saved["trace"][-1][0])
    shapes_design.main(["--smoke", "--out", str(out), "--workers", "1", "--resume"])
    hist = pd.read_csv(out / "history.csv")
    assert hist[hist.start == len(starts) - 1].iteration.max() > saved_iteration  # continued past it
    assert pd.read_csv(out / "starts.csv").optimized[0] == starts.optimized[0]  # the finished start kept
    with pytest.raises(ValueError, match="between the circumscribed circles"):
        shapes_design.main(["--smoke", "--out", str(tmp_path / "tight"), "--lattice", "0.45"])


def test_the_optimum_layout_read_from_a_table_run_has_the_optimum_value(tmp_path):
    """The optimum's layout read back from a published table (its csv, or a runs folder) has the
    T-matrix value the study recorded for it: the layout is stored at full precision."""
    import control
    from control.gbo import LayoutObjective
    from studies.table1 import optimum_layout

    csv = Path(__file__).parents[1] / "docs" / "results" / "table1_quick_3layouts" / "table1.csv"
    table = pd.read_csv(csv)
    rows = table[table.method == "optimum"]
    assert len(rows) == 8  # 4 configurations x 2 tasks
    runs = tmp_path / "runs"
    runs.mkdir()
    for r in rows.itertuples():
        (runs / f"{r.config}_{r.task}_optimum_00.json").write_text(json.dumps({"row": {"state": r.state}}))
        objective = LayoutObjective(control.Robot(r.config), r.task)
        for source in (csv, runs):
            d = optimum_layout(source, r.config, r.task)
            assert d.shape == (control.Robot(r.config).size,)
            assert objective.value(d) == pytest.approx(r.metric_tmatrix, rel=1e-9)
    with pytest.raises(ValueError, match="holds 0 optimum rows of R focus"):
        optimum_layout(csv, "R", "focus")


def test_truncation_smoke(tmp_path):
    """The truncation study at its smoke size: each (case, tolerance) row has the default orders and
    one fewer, the fewer orders never more accurate by much (the error falls with the order), the
    world-free cases' references above them; a resumed run reuses its finished cases and renders the
    same page."""
    from studies import truncation

    out = tmp_path / "tr"
    table = truncation.main(["--smoke", "--out", str(out)])
    assert set(table.offset) == {0, -1} and len(table) == 2 * 2 * 2
    base, fewer = table[table.offset == 0].reset_index(), table[table.offset == -1].reset_index()
    assert (fewer.worst >= 0.5 * base.worst).all() and (base.reference_order_max > base.order_max).all()
    assert (base[base.tolerance == 1e-10].worst < base[base.tolerance == 1e-6].worst.to_numpy()).all()
    page = (out / "results.md").read_text()
    assert "![accuracy](accuracy.png)" in page and (out / "accuracy.png").exists()
    again = truncation.main(["--smoke", "--out", str(out), "--resume"])
    assert again.equals(table)


def test_shapes_smoke(tmp_path):
    """The shapes study at its smoke size: one checks row per curve and kind, energy conserved and
    the circle's closed form met to 1e-10, a convergence series per case that reaches round-off, a
    resume that reuses the cases and renders the same page."""
    from studies import shapes

    out = tmp_path / "sh"
    checks = shapes.main(["--smoke", "--out", str(out)])
    assert len(checks) == 2 and (checks.unitarity < 1e-10).all() and (checks.reciprocity < 1e-10).all()
    assert checks.closed_form.dropna().lt(1e-10).all() and checks.far_field_mfs.dropna().lt(1e-8).all()
    conv = pd.read_csv(out / "convergence.csv")
    assert conv.groupby("curve").error.min().lt(1e-12).all() and (out / "convergence.png").stat().st_size > 0
    assert shapes.main(["--smoke", "--out", str(out), "--resume"]).equals(checks)
    assert render(out) == (out / "results.md").read_text()
    with pytest.raises(ValueError, match="valid curves"):
        shapes.main(["--smoke", "--out", str(tmp_path / "bad"), "--curves", "hexagon"])


def test_a_training_recipe_without_its_settings_is_refused_by_name():
    """A recipe lacking a setting the trainer needs names what it lacks; one written before the later
    settings existed gets their defaults."""
    from studies.models import recipe

    with pytest.raises(ValueError, match=r"lacks \['epochs', 'lr'\]"):
        recipe(dict(preset="cpu", horizon=20, steps_per_epoch=10, batch=4))
    old = recipe(dict(preset="cpu", horizon=20, epochs=2, steps_per_epoch=10, batch=4, lr=1e-3))
    assert old["warmup"] == 0 and old["log_weight"] == 0.0 and old["keep_epochs"] is False


def test_generalization_smoke(tmp_path):
    """The generalization benchmark at its smoke size, with a user's controller: one row per cell and
    method, the optimum's ratio 1 by construction, the memorizer on the nearest training task's best
    layout, the single-start GBO on start i; a resume reruns nothing; bad settings are refused."""
    from control.families import get_family
    from control.scenarios import get_configuration
    from studies import generalization

    out = tmp_path / "gen"
    argv = ["--smoke", "--out", str(out), "--workers", "1", "--families", "suppress", "--controller"]
    example = str(Path(__file__).resolve().parents[1] / "docs" / "examples" / "away_from_source.py") + ":make_policy"
    summ = generalization.main([*argv, "helpers:hold_still", "--controller", example])
    methods = {"random", "gbo", "memorizer", "optimum", "helpers.hold_still", "away_from_source.make_policy"}
    assert set(summ.method) == methods
    assert summ.set_index("method").loc["optimum", "ratio"] == 1.0
    table, runs = pd.read_csv(out / "optima.csv"), pd.read_csv(out / "runs.csv")
    fam = get_family("suppress")
    near, _ = fam.nearest(fam.get("test", 0), "train")
    train = table[(table.stream == "train")]
    assert train.task_id.tolist() == [near]
    memo = runs[runs.method == "memorizer"].iloc[0]
    assert memo.source_x == fam.get("test", 0).source[0]  # run on the test task, with the training answer
    away = runs[runs.method == "away_from_source.make_policy"].iloc[0]
    start = get_configuration("P1").initial_state(0, "test")
    end = np.array([float(v) for v in away.state_end.split()])
    source = np.array(fam.get("test", 0).source)
    assert np.linalg.norm(end - source) > np.linalg.norm(start - source) + 1.0  # it moved away from the source
    starts = pd.read_csv(out / "starts.csv")
    best_train = starts[starts.stream == "train"].sort_values("metric_tmatrix").state.iloc[0]
    assert train.state.iloc[0] == best_train
    files = sorted((out / "runs").iterdir())
    stamps = [f.stat().st_mtime_ns for f in files]
    generalization.main([*argv, "helpers:hold_still", "--controller", example, "--resume"])
    assert [f.stat().st_mtime_ns for f in sorted((out / "runs").iterdir())] == stamps
    with pytest.raises(ValueError, match="module:factory"):
        generalization.main([*argv, "hold_still"])
    with pytest.raises(ValueError, match="has 8 test tasks"):
        generalization.main(["--smoke", "--out", str(tmp_path / "x"), "--test-tasks", "9"])
    with pytest.raises(ValueError, match="single-start GBO is start i"):
        generalization.main(["--smoke", "--out", str(tmp_path / "y"), "--layouts", "3"])
    with pytest.raises(ValueError, match="family 'suppress_near' serves none of the configurations"):
        generalization.main(["--smoke", "--out", str(tmp_path / "z"), "--families", "suppress_near"])
    cells = generalization.served_cells(["P1", "P2s"], ["suppress", "suppress_near"])
    assert cells == [("P1", "suppress"), ("P2s", "suppress"), ("P2s", "suppress_near")]


def test_the_far_corner_rule_places_the_pair_on_the_ray_to_the_source():
    """docs/examples/far_corner.py: the rear cylinder in the corner of P2s's bounds farthest from the
    source, the front one 2.78 m from it towards the source, each cylinder to the nearer place; a
    feasible layout of P2s."""
    import importlib.util
    from types import SimpleNamespace

    from control.robot import Robot

    path = Path(__file__).resolve().parents[1] / "docs" / "examples" / "far_corner.py"
    spec = importlib.util.spec_from_file_location("far_corner", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    robot = Robot("P2s")
    rule = module.make_policy(SimpleNamespace(unwrapped=SimpleNamespace(robot=robot)))
    source = np.array([-7.5, 3.0])
    goal = rule.goal(np.array([4.0, -4.0, 0.0, 0.0]), source).reshape(2, 2)
    assert np.allclose(goal[0], [5.0, -5.0])  # the first cylinder, nearer the corner, takes it
    ray = (source - goal[0]) / np.linalg.norm(source - goal[0])
    assert np.allclose(goal[1], goal[0] + 2.78 * ray)
    assert robot.config.is_feasible(goal.ravel())
    assert np.allclose(rule.goal(np.array([0.0, 0.0, 4.0, -4.0]), source).reshape(2, 2), goal[::-1])
    with pytest.raises(ValueError, match="places two cylinders"):
        module.make_policy(SimpleNamespace(unwrapped=SimpleNamespace(robot=Robot("P4"))))


def test_generalization_learned_smoke(tmp_path):
    """The learned methods of the generalization benchmark at smoke size: task-conditioned AEM and
    NODE trained per family on its training tasks only (every episode's task one of them), run by the
    MPC on the test task with two training seeds, and compared paired."""
    import h5py

    from control.families import get_family
    from studies import generalization

    out = tmp_path / "gen"
    argv = [
        "--smoke",
        "--out",
        str(out),
        "--workers",
        "1",
        "--families",
        "suppress",
        "--methods",
        "optimum",
        "aem",
        "node",
        "--descent-episodes",
        "16",
    ]
    with pytest.raises(ValueError, match="a multiple of the 16 training tasks of family 'suppress'"):
        generalization.main([*argv[:-1], "8"])
    summ = generalization.main(argv)
    learned = summ[summ.method.isin(["aem", "node"])]
    assert len(learned) == 2 and (learned.seeds == 2).all() and np.isfinite(learned.ratio).all()
    pairs = pd.read_csv(out / "paired.csv")
    assert len(pairs) == 1 and pairs.verdict.iloc[0] in ("AEM better", "NODE better", "not distinguishable")
    train = {t.vector().tobytes() for t in get_family("suppress").tasks("train")}
    shards = sorted((out / "models" / "suppress" / "data" / "P1").glob("seed*/*.h5"))
    descent = sorted((out / "models" / "suppress" / "data" / "P1").glob("descent100/*.h5"))
    assert shards and descent
    for path in shards + descent:
        with h5py.File(path) as f:
            for name in f:
                if name.startswith("episode_"):
                    assert f[name]["task"][()].astype(float).tobytes() in train  # no test task in any dataset
    runs = pd.read_csv(out / "runs.csv")
    assert sorted(runs[runs.method == "aem"].training_seed.unique().tolist()) == [0, 1]
    # each model joined the family's descent set (16 chains, one per training task), as the page says
    manifest = json.loads((out / "models" / "suppress" / "models" / "MANIFEST.json").read_text())["models"]
    for entry in manifest.values():
        (joined,) = entry["joined"]
        assert joined["family"] == "suppress" and joined["policy_options"]["chains"] == 16
        assert "--family suppress" in entry["commands"][1] and entry["commands"][2].endswith("--task-conditioned")
    assert "joined with a descent set of 16 episodes" in (out / "results.md").read_text()
    recorded = json.loads((out / "results.json").read_text())["data"]  # each family's recipe
    assert list(recorded) == ["suppress"] and recorded["suppress"]["descent"]["tasks"] == ["suppress"]


@pytest.mark.slow
def test_generalization_sac_smoke(tmp_path):
    """SAC in the generalization benchmark at smoke size: trained per training seed on the family's
    training tasks for its whole budget, then run on the test task (about a minute)."""
    from studies import generalization

    out = tmp_path / "gen"
    argv = ["--smoke", "--out", str(out), "--workers", "1", "--families", "suppress", "--methods", "optimum", "sac"]
    summ = generalization.main(argv)
    row = summ.set_index("method").loc["sac"]
    assert row.seeds == 2 and np.isfinite(row.ratio)
    for k in (0, 1):
        done = json.loads((out / "sac" / "suppress" / "P1" / f"seed{k}" / "summary.json").read_text())
        assert done["actions"] == generalization.PRESETS["smoke"]["sac"]["budget"]


def test_data_reach_smoke(tmp_path):
    """The data-reach study at smoke size: a family descent set generated from nothing (one chain
    per training task), each incumbent evaluated on the T-matrix against its task's optimum, and the
    same set measured again through ``--dataset``."""
    from studies import data_reach

    out = tmp_path / "reach"
    with pytest.raises(ValueError, match="a positive multiple of the 16 training tasks of family 'suppress'"):
        data_reach.main(["--smoke", "--out", str(tmp_path / "bad"), "--episodes", "8"])
    per_episode = data_reach.main(["--smoke", "--out", str(out), "--workers", "1", "--descent", "migrate=1"])
    assert per_episode.episode.tolist() == [0, 1] and (per_episode.chains == 16).all()
    chains = pd.read_csv(out / "chains.csv")
    assert sorted(chains.chain.unique()) == list(range(16)) and (chains.task_id == chains.chain).all()
    starts, best = pd.read_csv(out / "starts.csv"), pd.read_csv(out / "optima.csv")
    assert len(starts) == 16 * (2 + 1) and len(best) == 16
    last = chains[chains.episode == 1].set_index("task_id")
    basin = starts[starts.kind == "basin"].set_index("task_id")
    # the chain's incumbent evaluated by the study and by GBO's own objective at the start: one number
    np.testing.assert_allclose(basin.initial_metric.loc[last.index], last.metric_tmatrix, rtol=1e-10)
    # suppression: no incumbent beats its task's optimum (the best of the starts, one from it)
    assert (last.ratio >= 1 - 1e-9).all() and np.isfinite(chains.ratio).all()
    page = (out / "results.md").read_text()
    assert "16 episodes in 16 chains" in page and "sit in their optimum's basin" in page
    assert "trying the incumbents of the 1 other chains that ended the last segment with the best" in page
    assert json.loads((out / "data" / "dataset.json").read_text())["policy_options"]["migrate"] == 1
    again = data_reach.main(
        ["--smoke", "--out", str(tmp_path / "given"), "--dataset", str(out / "data"), "--starts", "1"]
    )
    assert again.chains.tolist() == [16, 16]
    given = pd.read_csv(tmp_path / "given" / "chains.csv")
    assert given.state.tolist() == chains.state.tolist()  # the same set read back, layout for layout
    with pytest.raises(FileNotFoundError, match="not a dataset folder"):
        data_reach.main(["--smoke", "--out", str(tmp_path / "none"), "--dataset", str(tmp_path)])
    with pytest.raises(ValueError, match="a given --dataset has its own"):
        data_reach.main(
            ["--smoke", "--out", str(tmp_path / "x"), "--dataset", str(out / "data"), "--descent", "hold=4"]
        )
