"""Tables, goals and figures of the comparison study (:mod:`studies.table1`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

__all__ = [
    "summarize",
    "compare",
    "goal_table",
    "paper_table",
    "seed_table",
    "compare_table",
    "latex_table",
    "goals",
    "results_page",
    "timeseries_figure",
    "animation",
]

from ._study import markdown_page, save_figure
from .intervals import classify, ratio_interval

LABELS = {"random": "Random", "node": "NODE-MPC", "aem": "AEM-MPC", "gbo": "GBO", "optimum": "GBO optimum"}
COLORS = {"random": "0.5", "node": "C2", "aem": "C0", "gbo": "C3", "optimum": "C1"}
#: Goals of the comparison: suppression AEM within 15 % of the single-start GBO and below NODE and
#: random; focusing AEM at least 3x random and above NODE.
SUPPRESS_TO_GBO, FOCUS_TO_RANDOM = 1.15, 3.0
CONFIG_ORDER = ("P1", "P2", "P4", "F2", "R")  # the paper's
LEARNED = ("node", "aem")


def _order(summary: pd.DataFrame) -> pd.DataFrame:
    order = {m: i for i, m in enumerate(LABELS)}
    order.update({c: i for i, c in enumerate(CONFIG_ORDER)})
    return summary.sort_values(
        ["task", "config", "method"], key=lambda c: c if c.name == "task" else c.map(order), ignore_index=True
    )


def _training_seed(df: pd.DataFrame) -> pd.Series:
    """The training seed of each row (-1 for methods without trained models)."""
    if "training_seed" not in df:
        return pd.Series(-1, index=df.index)
    return df["training_seed"].fillna(-1).astype(int)


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Per cell and method: mean and population std over every run (runs x training seeds), the
    number of runs (layouts) and training seeds, the spread of the per-training-seed means (min,
    max, sample std), and the ratios of the mean to random's, to the single-start GBO's and to the
    GBO optimum's."""
    df = df.assign(training_seed=_training_seed(df))
    rows = []
    for (config, task, method), g in df.groupby(["config", "task", "method"], sort=False):
        per_seed = g.groupby("training_seed").metric.mean()
        learned = (per_seed.index >= 0).all()
        rows.append(
            dict(
                config=config,
                task=task,
                method=method,
                mean=g.metric.mean(),
                std=g.metric.std(ddof=0),
                runs=g.seed.nunique(),
                training_seeds=len(per_seed) if learned else 0,
                seed_min=per_seed.min() if learned else np.nan,
                seed_max=per_seed.max() if learned else np.nan,
                seed_std=per_seed.std(ddof=1) if learned and len(per_seed) > 1 else np.nan,
            )
        )
    s = pd.DataFrame(rows)
    for ref in ("random", "gbo", "optimum"):
        base = s[s.method == ref].set_index(["config", "task"])["mean"]
        s[f"to_{ref}"] = [m / base.get(k, np.nan) for m, k in zip(s["mean"], zip(s.config, s.task))]
    return _order(s)


def _grid(df: pd.DataFrame, config: str, task: str, method: str) -> pd.DataFrame:
    """(training seeds, runs) metrics of one cell and method (one row for methods without seeds)."""
    g = df[(df.config == config) & (df.task == task) & (df.method == method)]
    return g.assign(training_seed=_training_seed(g)).pivot_table(
        index="training_seed", columns="seed", values="metric", aggfunc="mean"
    )


def _ratio(df: pd.DataFrame, config: str, task: str, method: str, ref: str):
    """``(interval, why)``: the interval of mean(method) / mean(ref) in a cell, paired on the
    training seeds and runs they share; ``(None, "no runs")`` if they share none, ``(None,
    "undefined")`` if a mean is not positive (a ratio of energies needs energy)."""
    a = _grid(df, config, task, method).dropna(axis=1)
    b = _grid(df, config, task, ref).dropna(axis=1)
    if ref == "optimum":
        pair = (a.to_numpy(), float(b.to_numpy().mean())) if not (a.empty or b.empty) else None
    else:
        runs = [r for r in a.columns if r in b.columns]
        if (b.index >= 0).all():  # paired: the same training-seed index and run
            seeds = [k for k in a.index if k in b.index]
            pair = (a.loc[seeds, runs].to_numpy(), b.loc[seeds, runs].to_numpy()) if seeds and runs else None
        else:
            pair = (a[runs].to_numpy(), b[runs].to_numpy().mean(axis=0)) if runs and not a.empty else None
    if pair is None:
        return None, "no runs"
    # positive means: per training seed where paired, otherwise over the runs (or the optimum's value)
    if (pair[0].mean(axis=1) <= 0).any() or (np.atleast_2d(pair[1]).mean(axis=-1) <= 0).any():
        return None, "undefined"
    return ratio_interval(*pair), ""


def compare(df: pd.DataFrame) -> pd.DataFrame:
    """AEM-MPC against NODE-MPC per cell: the ratio of means with its paired 95 % interval (same
    layouts, same training-seed index; :func:`studies.intervals.ratio_interval`), classed
    ``better`` / ``worse`` / ``indistinguishable`` for the AEM (suppress: a ratio below 1 is better;
    focus: above 1)."""
    rows = []
    for (config, task), _ in df.groupby(["config", "task"], sort=False):
        iv, _ = _ratio(df, config, task, "aem", "node")
        if iv is None:
            continue
        want = "<" if task == "suppress" else ">"
        verdict = {"met": "better", "missed": "worse"}.get(classify(iv, 1.0, want), "indistinguishable")
        rows.append(
            dict(
                config=config,
                task=task,
                ratio=iv.ratio,
                low=iv.low,
                high=iv.high,
                training_seeds=iv.seeds,
                runs=iv.runs,
                verdict=verdict,
            )
        )
    out = pd.DataFrame(rows, columns=["config", "task", "ratio", "low", "high", "training_seeds", "runs", "verdict"])
    return _order(out.assign(method="aem")).drop(columns="method")


#: (task, method compared, reference, comparison, threshold, label); None: reported, no goal.
GOALS = (
    ("suppress", "aem", "gbo", "<=", SUPPRESS_TO_GBO, f"AEM <= {SUPPRESS_TO_GBO:g} x GBO (single start)"),
    ("suppress", "aem", "optimum", None, None, "AEM vs the GBO optimum"),
    ("suppress", "aem", "node", "<", 1.0, "AEM < NODE"),
    ("suppress", "aem", "random", "<", 1.0, "AEM < random"),
    ("focus", "aem", "random", ">=", FOCUS_TO_RANDOM, f"AEM >= {FOCUS_TO_RANDOM:g} x random"),
    ("focus", "aem", "node", ">", 1.0, "AEM > NODE"),
    ("focus", "aem", "gbo", None, None, "AEM vs GBO (single start)"),
    ("focus", "aem", "optimum", None, None, "AEM vs the GBO optimum"),
)


def goal_table(df: pd.DataFrame) -> pd.DataFrame:
    """The goals per cell: the ratio of means with its 95 % interval, and ``met`` (the whole
    interval on the goal's side), ``missed`` (the whole interval on the other side), ``not
    distinguishable``, ``no runs`` (the reference was not run), ``undefined`` (a mean <= 0) or
    empty (reported only)."""
    rows = []
    for (config, task), g in df.groupby(["config", "task"], sort=False):
        if "aem" not in set(g.method):
            continue
        for t, method, ref, want, threshold, label in GOALS:
            if t != task:
                continue
            iv, why = _ratio(df, config, task, method, ref)
            row = dict(
                config=config,
                task=task,
                goal=label,
                reference=ref,
                ratio=np.nan,
                low=np.nan,
                high=np.nan,
                result=why if iv is None else ("" if want is None else classify(iv, threshold, want)),
            )
            if iv is not None:
                row.update(ratio=iv.ratio, low=iv.low, high=iv.high)
            rows.append(row)
    out = pd.DataFrame(rows, columns=["config", "task", "goal", "reference", "ratio", "low", "high", "result"])
    return _order(out.assign(method="aem")).drop(columns="method")


def _cells(summary: pd.DataFrame, fmt):
    methods = [m for m in LABELS if m in set(summary.method)]
    rows = []
    for (task, config), g in summary.groupby(["task", "config"], sort=False):
        g = g.set_index("method")
        rows.append((task, config, [fmt(g.loc[m], m) if m in g.index else "n/a" for m in methods]))
    return methods, rows


def _markdown(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]


def paper_table(summary: pd.DataFrame) -> str:
    """Markdown: one row per (task, config), mean +- std (Pa^2 m^2) per method, then the ratios."""
    methods, rows = _cells(
        summary, lambda r, m: f"{r['mean']:.3g}" if m == "optimum" else f"{r['mean']:.3g} ± {r['std']:.2g}"
    )
    head = ["task", "config"] + [LABELS[m] for m in methods]
    lines = _markdown(head, [[t, c] + v for t, c, v in rows])
    refs = [r for r in ("random", "gbo", "optimum") if r in methods]
    if refs:  # ratios need a reference method among the runs
        _, ratio_rows = _cells(summary, lambda r, m: " / ".join(f"{r[f'to_{x}']:.2f}" for x in refs))
        lines += [
            "",
            "Ratio of each method's mean to "
            + " / ".join(
                {"random": "random's", "gbo": "the single-start GBO's", "optimum": "the GBO optimum's"}[x] for x in refs
            )
            + " (suppress: lower is better; focus: higher is better):",
            "",
        ]
        lines += _markdown(head, [[t, c] + v for t, c, v in ratio_rows])
    runs = sorted(set(summary.runs))
    seeds = sorted(set(summary.training_seeds[summary.training_seeds > 0]))
    lines += [
        "",
        f"Steady-state metric (mean over the second half of the run) in Pa² m²: mean ± population std over "
        f"{', '.join(map(str, runs))} runs (layouts of the stream named above) per cell"
        + (f", times {', '.join(map(str, seeds))} training seeds for the learned methods" if seeds else "")
        + "; the GBO optimum is the best of its starts, one value per cell.",
    ]
    return "\n".join(lines)


def seed_table(summary: pd.DataFrame) -> str:
    """Markdown: the spread of the learned methods' per-training-seed means (min - max, sample std)."""
    learned = summary[summary.method.isin(LEARNED) & (summary.training_seeds > 0)]
    if learned.empty:
        return ""
    methods = [m for m in LEARNED if m in set(learned.method)]
    rows = []
    for (task, config), g in learned.groupby(["task", "config"], sort=False):
        g = g.set_index("method")
        rows.append(
            [task, config]
            + [
                f"{g.at[m, 'seed_min']:.3g} - {g.at[m, 'seed_max']:.3g} (std {g.at[m, 'seed_std']:.2g})"
                if m in g.index
                else "n/a"
                for m in methods
            ]
        )
    return "\n".join(_markdown(["task", "config"] + [f"{LABELS[m]}: seed means" for m in methods], rows))


def compare_table(comparison: pd.DataFrame) -> str:
    """Markdown of :func:`compare`."""
    rows = [
        [
            r.task,
            r.config,
            f"{r.ratio:.2f} [{r.low:.2f}, {r.high:.2f}]",
            f"{r.training_seeds} x {r.runs}",
            f"**{r.verdict}**" if r.verdict != "indistinguishable" else r.verdict,
        ]
        for r in comparison.itertuples()
    ]
    return "\n".join(_markdown(["task", "config", "AEM / NODE, 95 % interval", "pairs (seeds x runs)", "AEM is"], rows))


def goals(df: pd.DataFrame) -> str:
    """Markdown of :func:`goal_table`: each goal with its ratio, interval and result."""
    table = goal_table(df)
    rows = []
    for r in table.itertuples():
        numbers = {"no runs": f"(no runs of {r.reference})", "undefined": "(a mean <= 0)"}.get(
            r.result, f"{r.ratio:.2f}x [{r.low:.2f}, {r.high:.2f}]"
        )
        mark = {"met": "met", "missed": "**missed**"}.get(r.result, r.result)
        rows.append([r.task, r.config, r.goal, numbers, mark])
    return "\n".join(_markdown(["task", "config", "goal", "ratio of means [95 % interval]", "result"], rows))


def latex_table(summary: pd.DataFrame) -> str:
    """The main table as a LaTeX ``tabular`` (booktabs)."""
    methods, rows = _cells(
        summary,
        lambda r, m: (
            f"${r['mean']:.3g}$"
            if m == "optimum"
            else f"${r['mean']:.3g} \\pm {r['std']:.2g}$ ({r['to_random']:.2f}, {r['to_gbo']:.2f})"
        ),
    )
    lines = [
        r"\begin{tabular}{ll" + "c" * len(methods) + "}",
        r"\toprule",
        "task & config & " + " & ".join(LABELS[m] for m in methods) + r" \\",
        r"\midrule",
    ]
    lines += [f"{t} & {c} & " + " & ".join(v) + r" \\" for t, c, v in rows]
    lines += [
        r"\bottomrule",
        r"\end{tabular}",
        "% mean $\\pm$ std of the steady-state metric (Pa$^2$ m$^2$); in brackets the ratio to random, to the "
        "single-start GBO",
        "",
    ]
    return "\n".join(lines)


def _run_time(meta: dict) -> str:
    # a resumed table's wall time counts only its own invocation: the runs' total says what the whole costs
    if "run_s" not in meta:
        return ""
    return (
        f" The runs took {meta['run_s'] / 60:.0f} min of one worker in all ({meta['workers']} workers: about "
        f"{meta['run_s'] / 60 / max(1, meta['workers']):.0f} min of wall time without resuming)."
    )


def _runs(n: int) -> str:
    return "run 0" if n == 1 else f"runs 0-{n - 1}"


def _reference_note(meta: dict) -> str:
    """What a page whose optimum is a reference (``studies optimum``) says of it; nothing otherwise."""
    if "optimum_reference" not in meta:
        return ""
    note = (
        f" The optimum rows hold the reference optimum `{meta['optimum_reference']}` (SHA-256 "
        f"`{str(meta.get('optimum_reference_sha256'))[:12]}`, `python -m studies optimum`: the best of every GBO start "
        "and seeded layout, held static in the FDTD). The task is fixed, so every start of a cell shares this one "
        "optimum: the test layouts hold out starts, not answers."
    )
    r = meta.get("rebased")
    if r:
        note += (
            f" Re-based by `{r.get('command')}` at commit `{r.get('commit')}`"
            f"{' (with uncommitted changes)' if r.get('dirty') else ''} on {r.get('date')}: the optimum rows "
            "are new, every other row is the original run's."
        )
    return note


def results_page(df: pd.DataFrame, meta: dict) -> str:
    """The comparison's results page (markdown), a function of the tidy runs and the run's
    provenance only: the docs include it verbatim, so no number in them is typed by hand.

    Args:
        df: the tidy table (``table1.csv``).
        meta: ``results.json``: commit, date, command, preset, stream, runs, training seeds, GBO
            starts, machine, wall time.
    """
    from .report import provenance_line

    summary, comparison = summarize(df), compare(df)
    blocks = [
        provenance_line(meta) + _run_time(meta) + f" Layouts: {_runs(meta.get('runs'))} "
        f"of the `{meta.get('stream')}` stream, which no training dataset draws from; "
        f"{meta.get('training_seeds')} independently trained models per configuration and learned method; the "
        f"GBO optimum is the best of {meta.get('optimum_starts')} starts. Every number below is computed from "
        "`table1.csv` by `studies.table1_report.results_page`." + _reference_note(meta),
        "## Steady-state metric",
        paper_table(summary),
    ]
    if seed_table(summary):
        blocks += [
            "## Spread over training seeds",
            "Each learned method's mean over the runs, per training seed: the lowest and highest, and their "
            "sample std (Pa² m²).",
            seed_table(summary),
        ]
    if not comparison.empty:
        blocks += [
            "## AEM-MPC against NODE-MPC, paired",
            "Ratio of the means over the pairs (same test layout, same training-seed index), with its 95 % "
            "interval: a bootstrap over the layouts and Student's t over the training seeds "
            "(`studies/intervals.py`); *better* or *worse* when the whole interval lies on one side of 1.",
            compare_table(comparison),
        ]
    if "aem" in set(df.method):
        blocks += [
            "## Goals",
            "*met* / *missed*: the whole 95 % interval of the ratio lies on the goal's side / the "
            "other side; otherwise *not distinguishable*.",
            goals(df),
        ]
    return markdown_page(meta, "Comparison table", *blocks)


def timeseries_figure(series: pd.DataFrame, path: Path, configs) -> None:
    """Paper Fig. 4: mean +- 0.5 std over runs (and training seeds) of the controlled energy per
    action interval (focus: E_focus, suppress: E_sc), one column per task and one row per
    configuration; the single-start GBO dashed, the GBO optimum dotted."""
    configs = [c for c in configs if c in set(series.config)]
    tasks = [t for t in ("focus", "suppress") if t in set(series.task)]
    fig, axes = plt.subplots(len(configs), len(tasks), figsize=(5.2 * len(tasks), 3.0 * len(configs)), squeeze=False)
    for i, config in enumerate(configs):
        for j, task in enumerate(tasks):
            ax = axes[i, j]
            col = "E_focus" if task == "focus" else "E_sc"
            g = series[(series.config == config) & (series.task == task)]
            for method in LABELS:
                h = g[g.method == method]
                if h.empty:
                    continue
                stats = h.groupby("time")[col].agg(["mean", lambda x: x.std(ddof=0)])
                stats.columns = ["mean", "std"]
                t = stats.index.to_numpy()
                ls = {"gbo": "--", "optimum": ":"}.get(method, "-")
                ax.plot(t, stats["mean"], ls, color=COLORS[method], lw=1.2, label=LABELS[method])
                ax.fill_between(
                    t,
                    stats["mean"] - 0.5 * stats["std"],
                    stats["mean"] + 0.5 * stats["std"],
                    color=COLORS[method],
                    alpha=0.15,
                    lw=0,
                )
            ax.set_title(f"{config} {task}", fontsize=10)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(("E_focus" if task == "focus" else "E_sc") + " (Pa$^2$ m$^2$)")
            if i == 0 and j == 0:
                ax.legend(fontsize=8)
    save_figure(fig, path, dpi=110, tight=True)


def animation(frames: dict, path: Path, title: str = "", fps: int = 6, every: int = 1) -> None:
    """GIF of the scattered pressure of runs side by side (``{method: frames .npz}``), cylinders outlined."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from control.scenarios import WORLD

    data = {m: np.load(p) for m, p in frames.items()}
    methods = [m for m in ("aem", "node", "gbo", "random") if m in data]
    n = min(len(data[m]["field"]) for m in methods)
    h = WORLD.half_width
    fig, axes = plt.subplots(1, len(methods), figsize=(4.2 * len(methods), 4.2), squeeze=False)
    images, circles = [], []
    scale = max(float(np.percentile(np.abs(data[m]["field"].astype(np.float32)), 99.5)) for m in methods) or 1.0
    for ax, m in zip(axes[0], methods):
        im = ax.imshow(
            data[m]["field"][0].astype(np.float32),
            origin="lower",
            extent=(-h, h, -h, h),
            cmap="RdBu_r",
            vmin=-scale,
            vmax=scale,
        )
        ax.add_patch(plt.Rectangle((0, 0), h, h, fill=False, ls="--", color="k", lw=0.8))
        ax.plot(*WORLD.source_position, "k*", ms=8)
        ax.set_xticks([])
        ax.set_yticks([])
        cs = [
            plt.Circle(c, r, fill=False, color="k", lw=1.2) for c, r in zip(data[m]["centers"][0], data[m]["radii"][0])
        ]
        for c in cs:
            ax.add_patch(c)
        images.append(im)
        circles.append(cs)
        ax.set_title(LABELS[m])
    text = fig.suptitle(title)

    def update(k):
        for m, im, cs in zip(methods, images, circles):
            im.set_data(data[m]["field"][k].astype(np.float32))
            for c, xy, r in zip(cs, data[m]["centers"][k], data[m]["radii"][k]):
                c.center, c.radius = tuple(xy), float(r)
        text.set_text(f"{title}   scattered pressure, action {every * (k + 1)}")
        return images

    anim = FuncAnimation(fig, update, frames=n, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=64)
    plt.close(fig)
