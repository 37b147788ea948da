"""How far a candidate family's own test tasks lie from its nearest training task, against the
family's ``separation`` (the held-out distance its validation and test tasks keep from the training
tasks): can a larger separation put the test tasks where the optima have moved? No physics.

    python docs/experiments/suppress_transfer/density.py > docs/experiments/suppress_transfer/separation.txt
"""

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np

spec = importlib.util.spec_from_file_location("suppress_transfer_run", Path(__file__).with_name("run.py"))
run = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run)

print("family | separation m | test tasks' distance to the nearest of 16 training tasks: min / median / max m")
for name in ("near5t", "near5"):
    fam = run.CANDIDATES[name][0]
    for sep in (1.5, 2.0, 2.5, 3.0):
        f = dataclasses.replace(fam, separation=sep)
        try:
            near = [f.nearest(t, "train")[1] for t in f.tasks("test")]
        except RuntimeError:
            print(f"{name} | {sep} | cannot draw 4 validation and 8 test tasks in 100000 draws")
            continue
        print(f"{name} | {sep} | {min(near):.2f} / {np.median(near):.2f} / {max(near):.2f}")

print()
print("family | separation m | median distance to the nearest of 16 training tasks of the probe tasks at least the")
print("separation from them (the family's test draws: 2000 probes x 20 draws of the 16)")
for name in ("frame8", "near5t", "near5"):
    fam = run.CANDIDATES[name][0]
    rng = np.random.default_rng(1)
    probes = np.array([fam._draw(rng).source for _ in range(2000)])
    d = []
    for _ in range(20):
        train = np.array([fam._draw(rng).source for _ in range(16)])
        d.append(np.linalg.norm(probes[:, None] - train[None], axis=-1).min(axis=1))
    d = np.concatenate(d)
    for sep in (1.5, 2.0, 2.5):
        kept = d[d >= sep]
        print(f"{name} | {sep} | {np.median(kept):.2f} (of {kept.size / d.size:.0%} of the probes)")
