"""Data reach: how close a descent dataset's chains came to their tasks' optima.

A model learns the steady signal where its data went; a controller planning on it can reach no
better than what its data showed it. This study measures where the descent data
(:class:`control.DescentPolicy`, the set the generalization study joins with ``--descent-episodes``)
went. It generates the set from nothing (the generalization study's recipe: chain ``c`` improves
training task ``c mod count`` of the family on the FDTD's measured signal, seed
:data:`studies.generalization.DESCENT_SEED`), or reads one with ``--dataset``. After the fact, on the
T-matrix (nothing of it enters the data), it evaluates for each chain and each of its episodes the
incumbent the episode ended with (episode 0: the chain's first layout), and:

- each task's optimum: the best of ``starts`` GBO starts from training layouts ``0..starts-1`` and one
  more from the chain's last incumbent (``basin``: that start's end, the bottom of the basin the chain
  sits in; the chain is *in the optimum's basin* when it is within 5 % of the optimum);
- ``ratio``: the incumbent's metric over its task's optimum (suppression: >= 1, lower is better; focus:
  <= 1, higher is better), and its geometric mean and median over the chains after each episode.

Writes ``chains.csv`` (one row per chain and episode), ``optima.csv`` (one per task), ``starts.csv``,
``episodes.csv`` (per episode: the ratio's geometric mean, median and range over the chains),
``reach.png`` and the page.

    python -m studies data_reach --quick --out results/data_reach
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ._study import Study, check_names, figure, markdown_table, module_main, presets, save_figure
from .generalization import (
    CONFIGS,
    DESCENT_SEED,
    FAMILY_NAMES,
    WITHIN,
    cached_map,
    descent_option,
    migration_text,
    run_start,
)

PRESETS = presets(
    # the generalization study's quick descent set of one cell (--descent-episodes 96: 6 episodes per chain)
    dict(config="P2", family="suppress", episodes=96, starts=12, ppw=12.0, image_size=64, actions=200,
         descent=dict(hold=20, measure=5, warmup=30)),
    smoke=dict(config="P1", episodes=16, starts=2, ppw=8.0, image_size=16, actions=12,
               descent=dict(hold=3, measure=1, warmup=3)),
    full=dict(episodes=192, starts=24, ppw=20.0, image_size=128),
)  # fmt: skip


def _options(ap) -> None:
    descent_option(ap)
    ap.add_argument(
        "--dataset",
        type=Path,
        default=None,
        help="measure this finished descent dataset (its own configuration, family and episodes) instead of "
        "generating one",
    )


def _configure(cfg: dict, args) -> None:
    """Check the run's settings and apply the options: the preset's recipe with ``--descent``, or the
    given dataset's own configuration, family and episodes."""
    from learning.generation import descent_settings

    cfg["descent"] = dict(cfg["descent"], **descent_settings(args.descent))
    if args.dataset is not None:
        if args.descent:
            raise ValueError("--descent sets the generated set's recipe; a given --dataset has its own")
        spec = _spec(args.dataset)
        cfg.update(config=spec["config"], family=spec["family"], episodes=spec["episodes"])
        cfg["dataset"] = str(Path(args.dataset).resolve())
    else:
        cfg["dataset"] = None
    check_names([cfg["config"]], CONFIGS, "configuration")
    check_names([cfg["family"]], FAMILY_NAMES, "family")
    from control.families import get_family

    count = get_family(cfg["family"]).count("train")
    n = cfg["episodes"]
    if isinstance(n, bool) or not isinstance(n, int) or n < count or n % count:
        raise ValueError(
            f"--episodes must be a positive multiple of the {count} training tasks of family {cfg['family']!r} (one "
            f"chain per task, the same number of episodes each); got {n!r}"
        )
    if cfg["starts"] < 1:
        raise ValueError(f"--starts must be at least 1 GBO start per task; got {cfg['starts']}")
    return None


def _spec(folder) -> dict:
    """A finished family descent dataset's specification (a clear error for anything else)."""
    from learning.datasets import dataset_files

    folder = Path(folder)
    dataset_files(folder)  # a finished, consistent folder
    spec = json.loads((folder / "dataset.json").read_text())
    if spec.get("policy") != "descent" or not spec.get("family"):
        raise ValueError(
            f"{folder} holds a {spec.get('policy')!r} dataset of family {spec.get('family')!r}: the study measures a "
            "task family's descent set (policy 'descent', e.g. a generalization run's models/<family>/data/<config>/"
            "descent100)"
        )
    return spec


def _generate(cfg: dict, out: Path, workers: int) -> Path:
    """The preset's descent set under ``out/data`` (generated, or resumed), as the generalization
    study makes it for one cell."""
    from control.families import get_family
    from learning.generation import generate_dataset  # here: the environment loads only where data are made

    fam = get_family(cfg["family"])
    folder = out / "data"
    options = dict(cfg["descent"], chains=fam.count("train"), tasks=[fam.task])
    generate_dataset(
        cfg["config"],
        folder,
        cfg["episodes"],
        seed=DESCENT_SEED,
        image_size=cfg["image_size"],
        points_per_wavelength=cfg["ppw"],
        actions=cfg["actions"],
        workers=max(1, workers),
        stream="train",
        policy="descent",
        policy_options=options,
        family=cfg["family"],
    )
    return folder


def chains(folder) -> pd.DataFrame:
    """One row per chain and episode of a family descent set: ``chain, task_id, episode`` (0: the
    chain's first layout; ``s``: after its ``s``-th episode), ``state`` (the incumbent, m, as text),
    ``measured`` (its FDTD signal as the chain measured it, Pa^2 m^2; NaN at episode 0), ``holds`` and
    ``accepted`` (the layouts the episode tried, candidates and restarts, and those it kept)."""
    import h5py

    from learning.datasets import dataset_files, read_holds

    spec = _spec(folder)
    count, where = spec["policy_options"]["chains"], {}
    for path in dataset_files(folder):
        with h5py.File(path, "r") as f:
            where.update({int(name.split("_")[1]): path for name in f if name.startswith("episode_")})
    tasks = _family(spec).count("train")
    rows = []
    for c in range(count):
        task_id = c % tasks  # chain c improves training task c mod count (learning.generation)
        for s, e in enumerate(range(c, spec["episodes"], count), start=1):
            holds = read_holds(where[e], e)
            if s == 1:
                rows.append(_row(c, task_id, 0, holds["states"][0], None, 0, 0))
            tried = holds["kinds"] != "incumbent"  # the candidates and restarts (not the incumbent's re-measure)
            rows.append(
                _row(c, task_id, s, holds["chain"]["incumbent"], holds["chain"]["value"], int(tried.sum()),
                     int((holds["accepted"] & tried).sum()))
            )  # fmt: skip
    return pd.DataFrame(rows)


def _family(spec):
    from control.families import get_family

    return get_family(spec["family"])


def _row(chain, task_id, episode, state, measured, holds, accepted) -> dict:
    return dict(
        chain=chain,
        task_id=task_id,
        episode=episode,
        state=" ".join(repr(float(v)) for v in np.asarray(state, float)),
        measured=float("nan") if measured is None else float(measured),
        holds=holds,
        accepted=accepted,
    )


def _metric(job: dict) -> float:
    """The T-matrix metric (Pa^2 m^2) of one layout of one training task (``job``: config, family,
    task_id, state)."""
    from control.gbo import LayoutObjective
    from control.robot import Robot
    from control.scenarios import get_configuration

    spec = _family(job).get("train", job["task_id"])
    robot = Robot(spec.configuration(get_configuration(job["config"])))
    state = np.array([float(v) for v in job["state"].split()])
    return LayoutObjective(robot, spec.task).value(state)


def optima(starts: pd.DataFrame, sense: int) -> pd.DataFrame:
    """Per task: the optimum (best of its starts), its start, the basin start's end (``basin``, from the
    chain's last incumbent), whether that is within ``WITHIN`` of the optimum, and the layout starts
    within it."""
    rows = []
    for task_id, g in starts.groupby("task_id", sort=True):
        best = g.loc[(-sense * g.metric_tmatrix).idxmin()]
        basin = g[g.kind == "basin"].metric_tmatrix
        layout = g[g.kind == "layout"].metric_tmatrix
        close = lambda v: np.abs(v - best.metric_tmatrix) <= WITHIN * abs(best.metric_tmatrix)  # noqa: E731
        rows.append(
            dict(
                task_id=int(task_id),
                optimum=float(best.metric_tmatrix),
                best_start=f"{best.kind} {int(best.start)}",
                basin=float(basin.iloc[0]) if len(basin) else np.nan,
                in_basin=bool(close(basin).any()),
                layouts_within=int(close(layout).sum()),
                starts=len(g),
                state=best.state,
            )
        )
    return pd.DataFrame(rows)


def episodes_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per episode: the ratio's geometric mean, median, smallest and largest over the chains."""
    g = table.groupby("episode").ratio
    return pd.DataFrame(
        dict(
            geomean=g.apply(lambda r: float(np.exp(np.log(r).mean()))),
            median=g.median(),
            low=g.min(),
            high=g.max(),
            chains=g.size(),
        )
    ).reset_index()


def reach_figure(table: pd.DataFrame, per_episode: pd.DataFrame, family: str, path: Path) -> None:
    """Each chain's ratio to its task's optimum after each episode (log scale), and their geometric mean."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for _, g in table.groupby("chain"):
        ax.plot(g.episode, g.ratio, color="0.7", lw=0.8)
    ax.plot(per_episode.episode, per_episode.geomean, "k-o", lw=2, label="geometric mean over the chains")
    ax.axhline(1.0, color="tab:green", ls="--", label="each task's optimum")
    ax.set_yscale("log")
    ax.set_xlabel("episodes of the chain (0: its first layout)")
    ax.set_ylabel("incumbent metric / task's optimum (T-matrix)")
    ax.set_title(f"descent chains, {family}: where the data went")
    ax.legend(loc="best", fontsize=8)
    save_figure(fig, path, tight=True, dpi=110)


def _run(run) -> pd.DataFrame:
    cfg, out, args = run.cfg, run.out, run.args
    with run.timed("data"):
        folder = Path(cfg["dataset"]) if cfg["dataset"] else _generate(cfg, out, args.workers)
    spec = _spec(folder)
    sense = 1 if _family(spec).task == "focus" else -1
    table = chains(folder)
    table.insert(0, "config", spec["config"])
    table.insert(1, "family", spec["family"])
    with run.timed("T-matrix of the incumbents"):
        jobs = [
            dict(config=r.config, family=r.family, task_id=int(r.task_id), state=r.state) for r in table.itertuples()
        ]
        table["metric_tmatrix"] = [_metric(j) for j in jobs]
    last = table[table.episode == table.episode.max()].set_index("chain")
    starts_dir = out / "starts"
    starts_dir.mkdir(exist_ok=True)
    jobs = [
        dict(config=spec["config"], family=spec["family"], stream="train", task_id=int(t), start=s)
        for t in sorted(table.task_id.unique())
        for s in range(cfg["starts"])
    ]
    jobs += [
        dict(
            config=spec["config"],
            family=spec["family"],
            stream="train",
            task_id=int(r.task_id),
            start=int(c),
            initial=r.state,
            kind="basin",  # from the chain's last incumbent: the bottom of the basin it sits in
        )
        for c, r in last.iterrows()
    ]

    def path(job):
        kind = "b" if job.get("initial") is not None else ""
        return starts_dir / f"task{job['task_id']:02d}_{kind}{job['start']:03d}.json"

    with run.timed("GBO starts"):
        cached_map(run_start, jobs, path, args.workers, "GBO starts")
    starts = pd.DataFrame([json.loads(path(j).read_text()) for j in jobs])
    starts.to_csv(out / "starts.csv", index=False)
    best = optima(starts, sense)
    best.to_csv(out / "optima.csv", index=False)
    table["optimum"] = table.task_id.map(best.set_index("task_id").optimum)
    table["ratio"] = table.metric_tmatrix / table.optimum
    table.to_csv(out / "chains.csv", index=False)
    per_episode = episodes_table(table)
    per_episode.to_csv(out / "episodes.csv", index=False)
    reach_figure(table, per_episode, spec["family"], out / "reach.png")
    run.write_results(
        config=spec["config"],
        family=spec["family"],
        episodes=spec["episodes"],
        chains=spec["policy_options"]["chains"],
        descent=spec["policy_options"],
        grid=dict(points_per_wavelength=spec["points_per_wavelength"], image_size=spec["image_size"]),
        dataset=cfg["dataset"],
        starts=cfg["starts"],
        workers=args.workers,
    )
    print(per_episode.to_string(index=False))
    return per_episode


FILES = ("chains.csv", "optima.csv", "starts.csv", "episodes.csv", "reach.png")


def render(page) -> str:
    """The results page, from ``episodes.csv``, ``chains.csv``, ``optima.csv`` and ``results.json``."""
    meta = page.meta
    per_episode, table, best = page.csv("episodes.csv"), page.csv("chains.csv"), page.csv("optima.csv")
    focus = meta["family"] == "focus"
    better = "higher" if focus else "lower"
    last = table[table.episode == table.episode.max()].merge(best[["task_id", "basin", "in_basin"]], on="task_id")
    source = (
        f"the finished set `{Path(meta['dataset']).name}` given with `--dataset`"
        if meta.get("dataset")
        else f"generated from nothing by this run (seed {DESCENT_SEED}, the generalization study's recipe)"
    )
    opts = meta["descent"]
    return page.markdown(
        f"Data reach: the descent chains of {meta['family']} on {meta['config']}",
        page.provenance(),
        f"The descent set: {meta['episodes']} episodes in {meta['chains']} chains, chain c improving training task c "
        f"of family `{meta['family']}` on the FDTD's measured signal alone (holds of {opts.get('hold')} actions measured "
        f"over the last {opts.get('measure')}"
        + migration_text(opts)
        + f"; grid {meta['grid']['points_per_wavelength']:g} points per wavelength), "
        f"{source}. Each incumbent is evaluated afterwards on the T-matrix (nothing of it entered the data) against its "
        f"task's optimum: the best of {meta['starts']} GBO starts from training layouts and one from the chain's last "
        f"incumbent. Ratio: the incumbent's metric over the optimum ({better} is better; 1.00 is the optimum).",
        "After each episode of the chains (episode 0: their first layouts):",
        markdown_table(
            "episode | geometric mean | median | best chain | worst chain",
            (
                f"{int(r.episode)} | {r.geomean:.3g} | {r.median:.3g} | "
                f"{(r.high if focus else r.low):.3g} | {(r.low if focus else r.high):.3g}"
                for r in per_episode.itertuples()
            ),
        ),
        figure("reach.png"),
        f"After the last episode, {int(last.in_basin.sum())} of {len(last)} chains sit in their optimum's basin (GBO "
        f"from the chain's incumbent ends within {WITHIN:.0%} of the optimum); per chain (metrics in Pa² m²):",
        markdown_table(
            "chain | task | first layout / optimum | last incumbent / optimum | its basin's bottom / optimum | "
            "in the optimum's basin | layouts tried | kept",
            (
                f"{int(r.chain)} | {int(r.task_id)} | "
                f"{table[(table.chain == r.chain) & (table.episode == 0)].ratio.iloc[0]:.3g} | {r.ratio:.3g} | "
                f"{r.basin / r.optimum:.3g} | {'yes' if r.in_basin else 'no'} | "
                f"{int(table[table.chain == r.chain].holds.sum())} | {int(table[table.chain == r.chain].accepted.sum())}"
                for r in last.itertuples()
            ),
        ),
        "Every incumbent in `chains.csv`, the GBO starts in `starts.csv`, the optima's layouts in `optima.csv`.",
    )


STUDY = Study(
    "data_reach",
    __doc__,
    PRESETS,
    _run,
    render,
    FILES,
    options=_options,
    configure=_configure,
    overrides=dict(
        config=f"one of {list(CONFIGS)}",
        family=f"one of {list(FAMILY_NAMES)}",
        episodes="episodes of the descent set (a multiple of the family's 16 training tasks: one chain each)",
        starts="GBO starts from training layouts per task",
    ),
    workers="parallel dataset shards and GBO starts (joblib)",
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
