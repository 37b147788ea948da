"""Learning speed: training throughput, MPC-sized predictions, dataset generation per episode.

Run: ``make bench`` (or ``python benchmarks/bench_learning.py [--repeat N] [--skip-data]``).
Figures are the best of N repeats in this run.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import best_time as best  # noqa: E402
from _machine import describe  # noqa: E402

from learning import aem, node  # noqa: E402,F401
from learning.checkpoints import build_model  # noqa: E402
from learning.model import (
    Normalization,  # noqa: E402
    parameter_count,
)

K = 25  # FDTD steps per action at 12 points per wavelength (the quick preset's data)
SPEC = dict(config="R", frames=3, image_size=32, steps_per_action=K, state_size=18, dt=1e-3 / K)
NORM = Normalization(0.36, 120.0, np.full(18, 0.2), np.full(18, 1.0), 250.0)


def model_rows(repeat, batch=16, horizon=20):
    rows = []
    torch.manual_seed(0)
    imgs = torch.randn(batch, 3, 32, 32) * 0.36
    states = 0.2 + 0.8 * torch.rand(batch, horizon + 1, 18)
    actions = torch.zeros(batch, horizon, 18)
    t0 = torch.rand(batch) * 0.1
    target = torch.rand(batch, 2, horizon * K)
    for name in ("aem", "node"):
        model = build_model(name, SPEC, NORM, "cpu")
        opt = torch.optim.Adam(model.parameters(), 1e-3)

        def step():
            loss = torch.mean((model(imgs, states, actions, t0) - target) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()

        step()
        t = best(step, repeat)
        rows.append(
            (
                f"{name} ({parameter_count(model)} parameters): training windows/s (batch {batch}, h = {horizon})",
                batch / t,
            )
        )
        d0 = np.full(18, 0.6)
        cand = np.random.default_rng(0).uniform(-50, 50, (256, 5, 18))
        model.eval()
        model.predict({"image": imgs[0].numpy()}, d0, cand, t0=0.1)
        rows.append(
            (
                f"{name}: predict 256 candidates x 5 actions (s)",
                best(lambda: model.predict({"image": imgs[0].numpy()}, d0, cand, t0=0.1), repeat),
            )
        )
    return rows


def data_rows():
    from learning.generation import generate_dataset

    rows = []
    for ppw in (12.0, 20.0):
        with tempfile.TemporaryDirectory() as tmp:
            generate_dataset(
                "R",
                Path(tmp) / "warm",
                1,
                image_size=32,
                points_per_wavelength=ppw,
                actions=1,
                workers=1,
                progress=False,
            )  # incident field cached, kernels compiled
            t = time.perf_counter()
            generate_dataset(
                "R", Path(tmp) / "d", 4, image_size=32, points_per_wavelength=ppw, workers=2, progress=False
            )
            wall = time.perf_counter() - t
        rows.append((f"dataset R at {ppw:g} points per wavelength: s per episode (200 actions), 2 workers", wall / 4))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-data", action="store_true")
    args = ap.parse_args(argv)
    print(f"machine: {describe()}, torch {torch.__version__} with {torch.get_num_threads()} threads")
    rows = model_rows(args.repeat)
    if not args.skip_data:
        rows += data_rows()
    print(pd.DataFrame(rows, columns=["figure", "value"]).to_markdown(index=False, floatfmt=".4g"))


if __name__ == "__main__":
    main()
