"""Tables, goals and figures of the comparison study (:mod:`studies.table1`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

__all__ = ["summarize", "paper_table", "latex_table", "goals", "timeseries_figure", "animation"]

LABELS = {"random": "Random", "node": "NODE-MPC", "aem": "AEM-MPC", "gbo": "GBO"}
COLORS = {"random": "0.5", "node": "C2", "aem": "C0", "gbo": "C3"}
#: Goals of issue 6: suppression AEM within 15 % of GBO and below NODE and random; focusing AEM at
#: least 3x random and above NODE.
SUPPRESS_TO_GBO, FOCUS_TO_RANDOM = 1.15, 3.0
CONFIG_ORDER = ("P1", "P2", "P4", "F2", "R")  # the paper's


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Mean, std (ddof 0), runs, and the ratios of the mean to random's and to GBO's, per cell."""
    g = df.groupby(["config", "task", "method"], sort=False).metric
    s = g.agg(mean="mean", std=lambda x: x.std(ddof=0), runs="size").reset_index()
    for ref in ("random", "gbo"):
        base = s[s.method == ref].set_index(["config", "task"])["mean"]
        key = list(zip(s.config, s.task))
        s[f"to_{ref}"] = [s["mean"].iat[i] / base.get(k, np.nan) for i, k in enumerate(key)]
    order = {m: i for i, m in enumerate(LABELS)}
    order.update({c: i for i, c in enumerate(CONFIG_ORDER)})
    return s.sort_values(["task", "config", "method"], key=lambda c: c if c.name == "task" else c.map(order),
                         ignore_index=True)


def _cells(summary: pd.DataFrame, fmt):
    methods = [m for m in LABELS if m in set(summary.method)]
    rows = []
    for (task, config), g in summary.groupby(["task", "config"], sort=False):
        g = g.set_index("method")
        rows.append((task, config, [fmt(g.loc[m]) if m in g.index else "n/a" for m in methods]))
    return methods, rows


def paper_table(summary: pd.DataFrame) -> str:
    """Markdown: one row per (task, config), mean +- std (Pa^2 m^2) per method, then the ratios."""
    methods, rows = _cells(summary, lambda r: f"{r['mean']:.3g} ± {r['std']:.2g}")
    head = "| task | config | " + " | ".join(LABELS[m] for m in methods) + " |"
    lines = [head, "|" + " --- |" * (len(methods) + 2)]
    lines += [f"| {t} | {c} | " + " | ".join(v) + " |" for t, c, v in rows]
    _, ratio_rows = _cells(summary, lambda r: f"{r['to_random']:.2f} / {r['to_gbo']:.2f}")
    lines += ["", "Ratio of each method's mean to random's / to GBO's (suppress: lower is better; focus: higher "
              "is better):", "", head,
              "|" + " --- |" * (len(methods) + 2)]
    lines += [f"| {t} | {c} | " + " | ".join(v) + " |" for t, c, v in ratio_rows]
    runs = sorted(set(summary.runs))
    lines += ["", f"Steady-state metric (mean over the second half of the run) in Pa² m², mean ± population std "
              f"over {', '.join(map(str, runs))} runs per cell."]
    return "\n".join(lines)


def latex_table(summary: pd.DataFrame) -> str:
    """The same as a LaTeX ``tabular`` (booktabs)."""
    methods, rows = _cells(summary, lambda r: f"${r['mean']:.3g} \\pm {r['std']:.2g}$ ({r['to_random']:.2f}, "
                                              f"{r['to_gbo']:.2f})")
    lines = [r"\begin{tabular}{ll" + "c" * len(methods) + "}", r"\toprule",
             "task & config & " + " & ".join(LABELS[m] for m in methods) + r" \\", r"\midrule"]
    lines += [f"{t} & {c} & " + " & ".join(v) + r" \\" for t, c, v in rows]
    lines += [r"\bottomrule", r"\end{tabular}",
              "% mean $\\pm$ std of the steady-state metric (Pa$^2$ m$^2$); in brackets the ratio to random, to GBO", ""]
    return "\n".join(lines)


def goals(summary: pd.DataFrame) -> str:
    """The issue's goals per configuration, each marked met or missed with its numbers."""
    lines = ["| task | config | goal | numbers | met |", "| --- | --- | --- | --- | --- |"]
    for (task, config), g in summary.groupby(["task", "config"], sort=False):
        m = g.set_index("method")["mean"]
        if "aem" not in m:
            continue
        aem = m["aem"]

        def vs(ref, test, factor=None):  # (numbers, met) against a reference method; n/a if it was not run
            if ref not in m:
                return f"{aem:.3g} vs (no {ref} runs)", None
            text = f"{aem:.3g} vs {m[ref]:.3g}" + (f" ({aem / m[ref]:.2f}x)" if factor is not None else "")
            return text, (None if test is None else bool(test(aem, m[ref])))

        if task == "suppress":
            rows = [(f"AEM <= {SUPPRESS_TO_GBO:g} x GBO", *vs("gbo", lambda a, r: a <= SUPPRESS_TO_GBO * r, 1)),
                    ("AEM < NODE", *vs("node", lambda a, r: a < r)),
                    ("AEM < random", *vs("random", lambda a, r: a < r))]
        else:
            rows = [(f"AEM >= {FOCUS_TO_RANDOM:g} x random", *vs("random", lambda a, r: a >= FOCUS_TO_RANDOM * r, 1)),
                    ("AEM > NODE", *vs("node", lambda a, r: a > r)),
                    ("AEM vs GBO (no goal)", *vs("gbo", None, 1))]
        checks = rows
        for goal, numbers, ok in checks:
            mark = "" if ok is None else ("yes" if ok else "**no**")
            lines.append(f"| {task} | {config} | {goal} | {numbers} | {mark} |")
    return "\n".join(lines)


def timeseries_figure(series: pd.DataFrame, path: Path, configs) -> None:
    """Paper Fig. 4: mean +- 0.5 std over runs of the controlled energy per action interval
    (focus: E_focus, suppress: E_sc), one column per task and one row per configuration; GBO dashed."""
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
                ls = "--" if method == "gbo" else "-"
                ax.plot(t, stats["mean"], ls, color=COLORS[method], lw=1.2, label=LABELS[method])
                ax.fill_between(t, stats["mean"] - 0.5 * stats["std"], stats["mean"] + 0.5 * stats["std"],
                                color=COLORS[method], alpha=0.15, lw=0)
            ax.set_title(f"{config} {task}", fontsize=10)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(("E_focus" if task == "focus" else "E_sc") + " (Pa$^2$ m$^2$)")
            if i == 0 and j == 0:
                ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def animation(frames: dict, path: Path, title: str = "", fps: int = 6, every: int = 1) -> None:
    """GIF of the scattered pressure of runs side by side (``{method: frames .npz}``), cylinders outlined."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from scatter.scenarios import WORLD

    data = {m: np.load(p) for m, p in frames.items()}
    methods = [m for m in ("aem", "node", "gbo", "random") if m in data]
    n = min(len(data[m]["field"]) for m in methods)
    h = WORLD.half_width
    fig, axes = plt.subplots(1, len(methods), figsize=(4.2 * len(methods), 4.2), squeeze=False)
    images, circles = [], []
    scale = max(float(np.percentile(np.abs(data[m]["field"].astype(np.float32)), 99.5)) for m in methods) or 1.0
    for ax, m in zip(axes[0], methods):
        im = ax.imshow(data[m]["field"][0].astype(np.float32), origin="lower", extent=(-h, h, -h, h), cmap="RdBu_r",
                       vmin=-scale, vmax=scale)
        ax.add_patch(plt.Rectangle((0, 0), h, h, fill=False, ls="--", color="k", lw=0.8))
        ax.plot(*WORLD.source_position, "k*", ms=8)
        ax.set_xticks([])
        ax.set_yticks([])
        cs = [plt.Circle(c, r, fill=False, color="k", lw=1.2) for c, r in zip(data[m]["centers"][0], data[m]["radii"][0])]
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
