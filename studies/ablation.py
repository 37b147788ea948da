"""What each change of the AEM's recipe does, measured on the validation stream, with NODE given
the same data and loss wherever they apply.

Each **variant** changes one thing of the recipe (AEM architecture 2, shipped until architecture 3
won here; travel-hold data, log-energy weight 0.1, the checkpoint of the best validation MSE) and is
trained for every configuration and training seed ``k`` on the dataset of family ``k`` of the
training stream (the same dataset for every variant of that policy). Every trained model is scored
on what no dataset drew and what no report uses (tuning belongs here, :mod:`control.scenarios`
streams):

- ``val_mse``: the mean squared error of ``E_sc`` and ``E_focus`` over every FDTD step of the
  twenty-action windows (stride 10) of a travel-hold dataset of the **validation stream**, in units
  of that dataset's steady mean ``E_ref`` (so that models normalized on different datasets are
  comparable); windows from the encoded image, as in MPC's planning;
- ``spearman`` / ``spearman_best_quarter`` / ``log_slope`` of each task's steady landscape
  (:func:`studies.landscape.landscape_rows`) at validation layouts ``0 .. layouts - 1``.

The ``on_policy`` variant is one on-policy round for both models: each recipe model's own
random-shooting MPC (the comparison table's planner, with its goal search) run in the FDTD with
exploration noise (``EXPLORATION`` of the speed limit) from training-stream layouts of family
``ON_POLICY_FAMILY + k``, half the episodes planning for each task, and the recipe's best
checkpoint fine-tuned on its dataset joined with those episodes; ``same_data`` gives the recipe
the same fine-tuning on its own dataset alone, so that the round's data, not its extra epochs, is
what the comparison measures. The ``rank_select`` variant is the recipe's own run with the checkpoint chosen afterwards by the
mean of both tasks' steady Spearman correlation at **other** validation layouts (runs
``SELECTION_OFFSET ..``; the recipe keeps every epoch's weights), so that choosing and scoring
never see the same layout. Outputs: ``ablation.csv`` (one row per config, variant, model, training
seed), ``summary.csv`` / ``summary.md`` (mean and std over training seeds), ``ablation.png`` and
the results page.

    python -m studies ablation --quick --out results/ablation        # P2, P4 x 2 seeds: about 3 h on 2 cores
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from control.scenarios import CONFIGURATIONS, get_configuration

from ._study import Study, figure, map_tasks, markdown_table, module_main, presets, save_figure
from .landscape import seed_summary
from .report import save_table
from .table1 import QUICK_MPC, SMOKE_MPC

#: Validation runs from which the rank-selected checkpoint is chosen: far from the scored ones.
SELECTION_OFFSET = 1000
#: Training-stream family of the on-policy episodes of training seed k: ON_POLICY_FAMILY + k, apart
#: from the datasets' families k (other initial layouts, the same stream).
ON_POLICY_FAMILY = 1000
EXPLORATION = 0.3  # the on-policy round's action noise, share of the speed limit


@dataclass(frozen=True)
class Variant:
    """One change of the recipe, and the models it applies to.

    Attributes:
        key: the name in the tables; label: what changes, in words.
        models: which of ``aem`` / ``node`` it is trained for (NODE wherever the change applies).
        policy: the datasets' policy (:data:`learning.generation.POLICIES`).
        log_weight: weight of the log-energy term; architecture: the AEM's.
        aem: the AEM's registry name (``aem``, ``aem_nolayers``, ``aem_nopml``).
        select: ``val_mse`` (the best validation MSE of the training split) or ``rank`` (the
            steady Spearman at the selection layouts, among the recipe's kept epochs).
        round: ``None`` (trained from scratch), ``on_policy`` (the recipe's best checkpoint
            fine-tuned on its dataset joined with episodes of its own MPC with exploration noise)
            or ``same_data`` (the same fine-tuning on the recipe's dataset alone: the budget
            control of the on-policy round).
        windows: the training windows' length in units of the recipe's horizon (1: the recipe's);
            longer windows score their cold starts on the last recipe-horizon actions only (windows
            that start at t = 0 whole), so that a cold start is scored after a history as long as the
            windows allow.
    """

    key: str
    label: str
    models: tuple = ("aem", "node")
    policy: str = "travel_hold"
    log_weight: float = 0.1
    architecture: int = 2
    aem: str = "aem"
    select: str = "val_mse"
    round: str | None = None
    windows: int = 1

    def __post_init__(self):
        if isinstance(self.windows, bool) or not isinstance(self.windows, int) or self.windows < 1:
            raise ValueError(
                f"windows is the training windows' length in recipe horizons, an integer >= 1; got {self.windows!r}"
            )

    def training(self, base: dict) -> dict:
        """The training options of this variant: the recipe's ``base``, with its windows."""
        if self.windows == 1:
            return base
        horizon = self.windows * int(base["horizon"])
        return dict(base, horizon=horizon, burn_in=horizon - int(base["horizon"]))

    def run_name(self, model: str) -> str:
        """The registry name of ``model`` in this variant."""
        return self.aem if model == "aem" else model

    @property
    def trains(self) -> bool:
        """False for a variant that only chooses another checkpoint of the recipe's run."""
        return self.select == "val_mse"

    @property
    def from_scratch(self) -> bool:
        return self.trains and self.round is None


#: The variants, each one change from the recipe (the registry's error lists the keys).
VARIANTS = {
    v.key: v
    for v in (
        Variant("recipe", "recipe: architecture 2 (shipped until architecture 3), travel-hold data, log weight 0.1"),
        Variant("random_data", "random-walk data instead of travel-hold", policy="random"),
        Variant("no_log", "no log-energy term (MSE alone)", log_weight=0.0),
        Variant(
            "architecture1", "AEM architecture 1 (32 nodes, first-order PML rule, floor 0.5)", ("aem",), architecture=1
        ),
        Variant("no_layers", "no absorbing layers (learned damping kept)", ("aem",), aem="aem_nolayers"),
        Variant("no_damping", "no damping at all (sigma = 0)", ("aem",), aem="aem_nopml"),
        Variant("rank_select", "recipe, checkpoint chosen by steady rank correlation", select="rank"),
        Variant("channels2", "two latent channels (AEM architecture 3)", ("aem",), architecture=3),
        Variant(
            "long_windows",
            "windows 3x as long (60 actions in quick), cold starts after t = 0 scored on their last 20",
            windows=3,
        ),
        Variant(
            "on_policy",
            "recipe + one on-policy round (own MPC episodes with exploration, fine-tuned)",
            round="on_policy",
        ),
        Variant(
            "same_data",
            "recipe + the on-policy round's fine-tuning on its own data (budget control)",
            round="same_data",
        ),
    )
}

_TRAINING = dict(preset="cpu", horizon=20, epochs=10, steps_per_epoch=100, batch=16, lr=3e-3, robot_encoder="cylinders")
_QUICK = dict(
    configs=["P2", "P4"],
    training_seeds=2,
    variants=list(VARIANTS),
    data=dict(episodes=48, actions=200, image_size=64, ppw=12.0),
    validation_episodes=8,
    layouts=100,
    training=_TRAINING,
    round=dict(episodes=8, epochs=4, lr=1e-3, configs=["P2"]),
    mpc=QUICK_MPC,  # the on-policy round's planner: the comparison table's (studies.table1)
)
#: The quick preset, and the others as its overrides.
PRESETS = presets(
    _QUICK,
    smoke=dict(
        configs=["P1"], training_seeds=1,
        variants=["recipe", "random_data", "no_layers", "rank_select", "on_policy", "long_windows"],
        data=dict(episodes=3, actions=16, image_size=16, ppw=8.0), validation_episodes=1, layouts=6,
        training=dict(_TRAINING, horizon=4, epochs=2, steps_per_epoch=2, batch=4),
        round=dict(episodes=2, epochs=1, lr=1e-3, configs=["P1"]), mpc=SMOKE_MPC,
    ),
    full=dict(
        configs=["P1", "P2", "P4", "F2"], training_seeds=3, validation_episodes=16, layouts=200,
        round=dict(episodes=24, epochs=4, lr=1e-3, configs=["P1", "P2", "P4", "F2"]),
    ),
)  # fmt: skip


def get_variant(key: str) -> Variant:
    if key not in VARIANTS:
        raise ValueError(f"unknown ablation variant {key!r}; valid variants are {sorted(VARIANTS)}")
    return VARIANTS[key]


def _train(data_folder, run, name, training: dict, variant: Variant, seed: int, keep: bool, init_from=None) -> str:
    from learning.training import train

    # resume=True: a finished run is loaded and left as it is, an interrupted one continues
    train(
        data_folder,
        run,
        name,
        resume=True,
        progress=False,
        threads=1,
        seed=int(seed),
        log_weight=variant.log_weight,
        architecture=variant.architecture,
        keep_epochs=keep,
        init_from=None if init_from is None else str(init_from),
        **training,
    )
    return str(run)


def _on_policy_data(config, folder, episodes, seed, gen: dict, options: dict) -> str:
    from common.threads import numba_threads_for_workers
    from learning.generation import generate_dataset

    with numba_threads_for_workers(1):  # several of these run side by side, one core each
        generate_dataset(
            config, folder, episodes, seed=seed, stream="train", policy="on_policy", policy_options=options, **gen
        )
    return str(folder)


def _rounds(run, rounds, seeds, folders, gen) -> None:
    """The on-policy round (and its budget control): each model's own MPC episodes with
    exploration noise (``ON_POLICY_FAMILY + k`` of the training stream), then the recipe's best
    checkpoint fine-tuned on its dataset joined with them (``same_data``: on its dataset alone)."""
    out, cfg = run.out, run.cfg
    recipe = out / "training"
    training = dict(cfg["training"], epochs=cfg["round"]["epochs"], lr=cfg["round"]["lr"])
    data_jobs, fit_jobs = [], []
    for config in cfg["round"]["configs"]:
        for v in rounds:
            for name in v.models:
                for k in seeds:
                    start = recipe / config / "recipe" / name / f"seed{k}" / "best.pt"
                    data = [folders[(config, v.policy, k)]]
                    if v.round == "on_policy":
                        folder = out / "data" / config / "on_policy" / name / f"seed{k}"
                        options = dict(
                            model=str(start), exploration=EXPLORATION, mpc=cfg["mpc"], tasks=["suppress", "focus"]
                        )
                        data_jobs.append((config, folder, cfg["round"]["episodes"], ON_POLICY_FAMILY + k, gen, options))
                        data.append(folder)
                    fine_tuned = recipe / config / v.key / name / f"seed{k}"
                    fit_jobs.append((data, fine_tuned, v.run_name(name), training, v, k, False, start))
    with run.timed("on-policy episodes, all models (s)"):
        list(map_tasks(lambda job: _on_policy_data(*job), data_jobs, run.args.workers))
    fit_jobs.sort(key=lambda j: j[2] != "node")
    with run.timed("on-policy round, fine-tuning (s)"):
        list(map_tasks(lambda job: _train(*job), fit_jobs, run.args.workers))


def validation_mse(model, dataset, reference: float, batch: int = 32) -> float:
    """Windowed MSE of ``model`` on ``dataset`` in units of ``reference`` (Pa^2 m^2): the model's
    own normalized MSE times ``(E_own / reference)^2``."""
    from learning.training import evaluate_loss

    own = evaluate_loss(model, dataset, "cpu", model.norm, batch)
    return float(own * (model.norm.energy / reference) ** 2)


def _landscape(model, config, layouts, truth) -> dict:
    from .landscape import landscape_rows

    row = {}
    for task in ("suppress", "focus"):
        r, _ = landscape_rows(model, config, task, layouts, truth[task])
        for m in ("spearman", "spearman_best_quarter", "log_slope"):
            row[f"{m}_{task}"] = r[m]
    return row


def _select_by_rank(run: Path, config, layouts, truth) -> tuple[Path, int]:
    """The kept epoch of ``run`` with the highest mean steady Spearman (both tasks) at ``layouts``."""
    from learning.checkpoints import load_model

    scores = []
    for path in sorted(run.glob("epoch*.pt")):
        row = _landscape(load_model(path, config), config, layouts, truth)
        scores.append((np.nanmean([row["spearman_suppress"], row["spearman_focus"]]), path))
    if not scores:
        raise FileNotFoundError(f"{run} keeps no epoch checkpoints (epoch*.pt): train the recipe with keep_epochs")
    best = max(scores, key=lambda s: np.nan_to_num(s[0], nan=-np.inf))[1]
    return best, int(best.stem.removeprefix("epoch"))


def _truths(config, runs, stream) -> dict:
    import control
    from control.gbo import LayoutObjective
    from control.scenarios import get_configuration

    layouts = np.array([get_configuration(config).initial_state(i, stream) for i in runs])
    robot = control.Robot(config)
    truth = {t: np.array([LayoutObjective(robot, t).value(d) for d in layouts]) for t in ("suppress", "focus")}
    return dict(layouts=layouts, truth=truth)


def _configure(cfg: dict, args) -> None:
    for name in cfg["configs"]:
        get_configuration(name)  # its error lists the valid configurations
    if args.configs:  # the on-policy round, in those of its configurations that are run
        cfg["round"] = dict(cfg["round"], configs=[c for c in cfg["round"]["configs"] if c in args.configs])
    for k in cfg["variants"]:
        get_variant(k)  # its error lists the valid variants
    if "recipe" not in cfg["variants"]:
        raise ValueError("the ablation compares against the recipe: keep 'recipe' among --variants")


def _run(run) -> pd.DataFrame:
    from learning.checkpoints import load_model
    from learning.generation import generate_dataset
    from learning.windows import WindowDataset

    from .models import check_held_out

    args, cfg, out = run.args, run.cfg, run.out
    variants = [get_variant(k) for k in cfg["variants"]]
    data, training = cfg["data"], cfg["training"]
    seeds = [args.seed + k for k in range(cfg["training_seeds"])]
    gen = dict(image_size=data["image_size"], points_per_wavelength=data["ppw"], actions=data["actions"], progress=True)
    gen["workers"] = args.workers
    # datasets: one per configuration, policy and training seed (training stream), and one of the
    # validation stream per configuration
    folders = {}
    for config in cfg["configs"]:
        for policy in sorted({v.policy for v in variants}):
            for k in seeds:
                folder = out / "data" / config / policy / f"seed{k}"
                with run.timed(f"dataset {config} {policy} seed{k} (s)"):
                    generate_dataset(config, folder, data["episodes"], seed=k, stream="train", policy=policy, **gen)
                folders[(config, policy, k)] = folder
        folder = out / "data" / config / "validation"
        generate_dataset(
            config, folder, cfg["validation_episodes"], seed=args.seed, stream="validation", policy="travel_hold", **gen
        )
        folders[(config, "validation")] = folder
    jobs = []
    for config in cfg["configs"]:
        for v in variants:
            if not v.from_scratch:
                continue
            for name in v.models:
                for k in seeds:
                    trained = out / "training" / config / v.key / name / f"seed{k}"
                    data_folder = folders[(config, v.policy, k)]
                    jobs.append((data_folder, trained, v.run_name(name), v.training(training), v, k, v.key == "recipe"))
    jobs.sort(key=lambda j: j[2] != "node")  # NODE trains slowest: first
    with run.timed("training, all runs (s)"):
        list(map_tasks(lambda job: _train(*job), jobs, args.workers))
    rounds = [v for v in variants if v.round is not None]
    if rounds:
        _rounds(run, rounds, seeds, folders, dict(gen, workers=1, progress=False))

    rows = []
    for config in cfg["configs"]:
        scored = _truths(config, range(cfg["layouts"]), "validation")
        chosen = _truths(config, range(SELECTION_OFFSET, SELECTION_OFFSET + cfg["layouts"]), "validation")
        val_set = WindowDataset(folders[(config, "validation")], horizon=training["horizon"], stride=10)
        reference = float(val_set.normalization().energy)
        for v in variants:
            if v.round is not None and config not in cfg["round"]["configs"]:
                continue  # the round is run in some configurations only (its MPC episodes are costly)
            for name in v.models:
                for k in seeds:
                    trained = out / "training" / config / ("recipe" if not v.trains else v.key) / name / f"seed{k}"
                    cached = out / "eval" / config / v.key / name / f"seed{k}.json"
                    if cached.exists():
                        rows.append(json.loads(cached.read_text()))
                        continue
                    if v.select == "rank":
                        path, epoch = _select_by_rank(trained, config, chosen["layouts"], chosen["truth"])
                    else:
                        path = trained / "best.pt"
                    model = load_model(path, config)
                    check_held_out(
                        model, np.concatenate([scored["layouts"], chosen["layouts"]]), "validation", str(path)
                    )
                    run_config = json.loads((trained / "config.json").read_text())
                    history = _history(trained)
                    epoch = int(np.argmin([h["val"] for h in history])) + 1 if v.select == "val_mse" else epoch
                    row = dict(
                        config=config,
                        variant=v.key,
                        model=name,
                        training_seed=k,
                        epoch=epoch,
                        val_mse=validation_mse(model, val_set, reference, training["batch"]),
                        **_landscape(model, config, scored["layouts"], scored["truth"]),
                        train_s=float(sum(h["seconds"] for h in history)),
                        parameters=run_config.get("parameters"),
                    )
                    cached.parent.mkdir(parents=True, exist_ok=True)
                    cached.write_text(json.dumps(row))
                    rows.append(row)
    df = pd.DataFrame(rows)
    df.to_csv(out / "ablation.csv", index=False)
    md = save_table(summarize(df), out, "summary", floatfmt=".3g")
    _figure(df, out / "ablation.png")
    run.write_results(
        stream="validation", **{k: cfg[k] for k in ("layouts", "validation_episodes", "training", "data")}
    )
    print(md)
    return df


def _history(run: Path) -> list:
    from learning.checkpoints import read_checkpoint

    return read_checkpoint(run / "last.pt")["history"]


METRICS = (
    "val_mse",
    "spearman_suppress",
    "spearman_focus",
    "spearman_best_quarter_suppress",
    "spearman_best_quarter_focus",
    "log_slope_suppress",
    "log_slope_focus",
)


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Mean and sample std over the training seeds, per config, variant and model."""
    return seed_summary(df, ["config", "variant", "model"], METRICS, epoch=("epoch", "mean"))


def render(page) -> str:
    """The results page of an ablation folder, from ``ablation.csv`` and ``results.json``."""
    meta, df = page.meta, page.csv("ablation.csv")
    fmt = lambda r, m, f=".2f": f"{getattr(r, m + '_mean'):{f}} ± {getattr(r, m + '_std'):{f}}"  # noqa: E731
    return page.markdown(
        "Ablation of the AEM's recipe",
        page.provenance(
            f" Scored on the `{meta['stream']}` stream: windowed MSE on {meta['validation_episodes']} travel-hold "
            "episodes (in units of their steady mean E_ref), steady landscapes at validation layouts "
            f"0-{meta['layouts'] - 1}; `rank_select` chooses its epoch at validation layouts {SELECTION_OFFSET}-"
            f"{SELECTION_OFFSET + meta['layouts'] - 1}. Mean ± sample std over the training seeds (each seed its own "
            "training-stream dataset); computed from `ablation.csv` by `studies.ablation.render`."
        ),
        "Variants (each one change of the recipe):",
        [f"- `{k}`: {get_variant(k).label}" for k in dict.fromkeys(df.variant)],
        markdown_table(
            "config | variant | model | seeds | validation MSE | Spearman suppress | Spearman focus | "
            "best quarter suppress | best quarter focus | slope suppress | slope focus | epoch",
            (
                f"{r.config} | `{r.variant}` | {r.model.upper()} | {r.training_seeds} | {fmt(r, 'val_mse', '.3f')} | "
                f"{fmt(r, 'spearman_suppress')} | {fmt(r, 'spearman_focus')} | "
                f"{fmt(r, 'spearman_best_quarter_suppress')} | {fmt(r, 'spearman_best_quarter_focus')} | "
                f"{fmt(r, 'log_slope_suppress')} | {fmt(r, 'log_slope_focus')} | {r.epoch:.1f}"
                for r in summarize(df).itertuples()
            ),
        ),
        "Against the recipe of the same model, configuration and training seed (mean over seeds): the ratio of "
        "validation MSE (below 1: the change helps), the change of the mean Spearman of both tasks and of the "
        "focus slope (above 0: it helps).",
        markdown_table(
            "config | variant | model | MSE / recipe | Δ Spearman | Δ focus slope",
            (
                f"{r.config} | `{r.variant}` | {r.model.upper()} | {r.val_mse_ratio:.2f} | {r.spearman_delta:+.2f} | "
                f"{r.slope_focus_delta:+.2f}"
                for r in _deltas(df).itertuples()
            ),
        ),
        figure("ablation.png"),
    )


def _deltas(df: pd.DataFrame) -> pd.DataFrame:
    """Each variant against the recipe of the same config, model and training seed, averaged over seeds."""
    base = df[df.variant == "recipe"].set_index(["config", "model", "training_seed"])
    rows = []
    for r in df[df.variant != "recipe"].itertuples():
        b = base.loc[(r.config, r.model, r.training_seed)]
        rows.append(
            dict(
                config=r.config,
                variant=r.variant,
                model=r.model,
                val_mse_ratio=r.val_mse / b.val_mse,
                spearman_delta=np.nanmean([r.spearman_suppress, r.spearman_focus])
                - np.nanmean([b.spearman_suppress, b.spearman_focus]),
                slope_focus_delta=r.log_slope_focus - b.log_slope_focus,
            )
        )
    if not rows:
        return pd.DataFrame(
            columns=["config", "variant", "model", "val_mse_ratio", "spearman_delta", "slope_focus_delta"]
        )
    return pd.DataFrame(rows).groupby(["config", "variant", "model"], sort=False).mean().reset_index()


def _figure(df: pd.DataFrame, path: Path) -> None:
    configs = list(dict.fromkeys(df.config))
    metrics = [
        ("val_mse", "validation MSE (E_ref$^2$)"),
        ("spearman_focus", "Spearman, focus"),
        ("log_slope_focus", "log-log slope, focus"),
    ]
    fig, axes = plt.subplots(
        len(configs), len(metrics), figsize=(4.2 * len(metrics), 3.2 * len(configs)), squeeze=False
    )
    s = summarize(df)
    for i, config in enumerate(configs):
        part = s[s.config == config]
        labels = [f"{r.variant}\n{r.model.upper()}" for r in part.itertuples()]
        colors = ["C0" if m == "aem" else "C1" for m in part.model]
        for j, (m, title) in enumerate(metrics):
            ax = axes[i, j]
            ax.barh(range(len(part)), part[f"{m}_mean"], xerr=part[f"{m}_std"].fillna(0), color=colors)
            ax.set_yticks(range(len(part)), labels, fontsize=6)
            ax.invert_yaxis()
            ax.set_title(f"{config}: {title}", fontsize=9)
    save_figure(fig, path, dpi=110, tight=True)


STUDY = Study(
    "ablation",
    __doc__,
    PRESETS,
    _run,
    render,
    ("ablation.csv", "ablation.png"),
    configure=_configure,
    overrides=dict(
        variants=f"a subset of {list(VARIANTS)}",
        configs=f"configurations to run (default: the preset's); any of {list(CONFIGURATIONS)}",
    ),
    workers="dataset workers, and models trained at a time",
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
