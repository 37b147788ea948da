"""Paired quick runs with the learning rate's warm-up (docs/experiments/warmup/results.md).

    python docs/experiments/warmup/run.py P2:aem:0:50 ...   # config:model:training seed:warmup, 2 workers
    python docs/experiments/warmup/run.py collect          # results.csv and the table of results.md

Each job repeats a shipped quick model's training (its config.json under SHIPPED_RUNS: dataset,
split, seed and options) with ``warmup`` steps, into OUT; warmup 0 is the shipped run itself.
"""

import json
import os
import sys
from multiprocessing import Pool
from pathlib import Path

SHIPPED_RUNS = Path("../retrain3/out/training")  # the runs behind studies/checkpoints/quick
OUT = Path("../warm/out")
HERE = Path(__file__).resolve().parent
KEEP = (
    "preset",
    "horizon",
    "epochs",
    "steps_per_epoch",
    "batch",
    "lr",
    "val_fraction",
    "early_fraction",
    "cold_fraction",
    "burn_in",
    "robot_encoder",
    "log_weight",
    "architecture",
)


def run(config, model, seed, warmup):
    return (
        SHIPPED_RUNS / config / model / f"seed{seed}"
        if warmup == 0
        else OUT / config / f"{model}-w{warmup}" / f"seed{seed}"
    )


def one(job):
    import torch

    torch.set_num_threads(1)
    from learning.training import train

    config, model, seed, warmup = job
    src = json.loads((SHIPPED_RUNS / config / model / f"seed{seed}" / "config.json").read_text())
    _, hist = train(
        src["data"],
        run(*job),
        model,
        seed=seed,
        warmup=warmup,
        resume=True,
        progress=False,
        threads=1,
        **{k: src[k] for k in KEEP},
    )
    return job, min(h["val"] for h in hist)


def collect():
    import pandas as pd
    import torch

    rows = []
    for model, seeds in (("aem", (0, 1, 2)), ("node", (0,))):
        for seed in seeds:
            for warmup in (0, 10, 50):
                ck = torch.load(run("P2", model, seed, warmup) / "last.pt", weights_only=False)
                rows.append(
                    dict(
                        config="P2",
                        model=model,
                        training_seed=seed,
                        warmup=warmup,
                        best_validation_mse=min(h["val"] for h in ck["history"]),
                        epochs=len(ck["history"]),
                    )
                )
    df = pd.DataFrame(rows)
    df.to_csv(HERE / "results.csv", index=False)
    table = df.pivot_table(index=["model", "training_seed"], columns="warmup", values="best_validation_mse")
    print(table.round(4).to_markdown())
    print("ratios to warmup 0:", {w: (table[w] / table[0]).round(3).tolist() for w in (10, 50)})


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if sys.argv[1:] == ["collect"]:
        collect()
    else:
        jobs = [(c, m, int(s), int(w)) for c, m, s, w in (j.split(":") for j in sys.argv[1:])]
        with Pool(2) as pool:
            for job, best in pool.imap_unordered(one, jobs):
                print(job, round(best, 4), flush=True)
