"""How near the GBO optimum do the shipped models' training data come?

For each configuration, every hold of the training datasets of the shipped quick models (the three
training seeds' datasets, paths from ``studies/checkpoints/quick/MANIFEST.json``): the mean signal of
the FDTD step interval 20 actions into the hold (the field has settled, docs/control.md). The share of
holds within 2x the cell's optimum (suppress: E_sc <= 2 x optimum; focus: E_focus >= optimum / 2),
with the optimum the steady FDTD metric of the table's ``optimum`` row.

    python docs/experiments/goal_search/data_coverage.py docs/results/table1_quick_3layouts/table1.csv > data_coverage.txt
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from learning.datasets import dataset_files, read_episode

MANIFEST = Path(__file__).resolve().parents[3] / "studies" / "checkpoints" / "quick" / "MANIFEST.json"
SETTLED = 20  # actions into a hold


def holds(folder) -> np.ndarray:
    """(m, 2) mean E_sc, E_focus of the step interval ``SETTLED`` actions into each hold."""
    out = []
    for shard in dataset_files(folder):
        with h5py.File(shard) as f:
            names = list(f.keys())
        for name in names:
            ep = read_episode(shard, int(name.split("_")[1]))
            still, run = np.all(ep["actions"] == 0.0, axis=1), 0
            for i, s in enumerate(still):
                run = run + 1 if s else 0
                if run == SETTLED:
                    out.append([ep["E_sc"][i].mean(), ep["E_focus"][i].mean()])
    return np.array(out)


def main():
    table = pd.read_csv(sys.argv[1])
    opt = table[table.method == "optimum"].set_index(["config", "task"]).metric
    manifest = json.loads(MANIFEST.read_text())["models"]
    print(
        "config  holds  suppress: optimum, min, 5th pct, median, share <= 2x opt, min / opt   "
        "focus: optimum, max, 95th pct, median, share >= opt/2, max / opt"
    )
    for config in ("P1", "P2", "P4", "F2"):
        folders = sorted({e["training"]["data"] for e in manifest.values() if e["config"] == config})
        h = np.vstack([holds(f) for f in folders])
        s, f = h[:, 0], h[:, 1]
        o_s, o_f = opt[config, "suppress"], opt[config, "focus"]
        print(
            f"{config:6s} {len(h):6d}  {o_s:8.2f} {s.min():7.2f} {np.percentile(s, 5):7.2f} {np.median(s):7.1f} "
            f"{np.mean(s <= 2 * o_s):7.3f} {s.min() / o_s:6.2f}   {o_f:8.1f} {f.max():7.1f} {np.percentile(f, 95):7.1f} "
            f"{np.median(f):7.1f} {np.mean(f >= o_f / 2):7.3f} {f.max() / o_f:6.2f}"
        )


if __name__ == "__main__":
    main()
