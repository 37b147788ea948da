"""How far a task drawn from a family lies from the nearest of N tasks drawn from it (task distance, m):
the memorizer's distance against the training tasks' count. No physics; seconds.

    python docs/experiments/task_transfer/density.py > docs/experiments/task_transfer/density.txt
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))

from control.families import get_family  # noqa: E402

print("family | N training tasks | median nearest distance m | 90th percentile (100 probe tasks x 20 draws of the N)")


def _vector(task) -> np.ndarray:
    return np.concatenate([task.source, task.region_center])


for name in ("focus", "suppress"):
    fam = get_family(name)
    test = fam.tasks("test")
    near = [fam.nearest(t, "train")[1] for t in test]
    print(
        f"{name}: the family's 8 test tasks lie {min(near):.2f}-{max(near):.2f} m from their nearest of its 16 training tasks"
    )
    rng = np.random.default_rng(1)
    probes = np.array([_vector(fam._draw(rng)) for _ in range(100)])
    for n in (16, 64, 256, 1024):
        d = []
        for _ in range(20):
            train = np.array([_vector(fam._draw(rng)) for _ in range(n)])
            d.append(np.linalg.norm(probes[:, None] - train[None], axis=-1).min(axis=1))
        d = np.concatenate(d)
        print(f"{name} | {n} | {np.median(d):.2f} | {np.percentile(d, 90):.2f}")
