"""The learning curve: the shipped recipe trained on nested budgets of descent data.

For each configuration and descent budget ``b`` (episodes of the configuration's descent set,
``studies.table1.DESCENT``: 8 chains from training-stream family 100, both tasks): AEM and NODE,
3 training seeds, each seed's own 48-episode travel-hold set joined with the **first b episodes**
of the descent set (``learning.first_episodes``: what a b-episode run of the same chains would have
bought, cut from the 192-episode set the shipped models saw, so the budgets are nested), with the
shipped quick recipe (``studies.table1._TRAINING``: the same optimizer steps at every budget, so the
data are the only change). ``b = 0`` is the travel-hold set alone. The 192-episode point is the
shipped models themselves (``studies/checkpoints/quick``).

    python docs/experiments/learning_curve/run.py --configs P2 F2 --budgets 0 48 96 \\
        --data ../descent/data --out ../curve

``--data`` is a ``data/`` folder of ``docs/experiments/descent/run.py`` (``<config>/seed<k>`` and
``<config>/descent100``): its datasets are linked or cut, never regenerated. Resumes: finished
trainings are reused (``studies.models.train_models``). The models of budget b are exported to
``OUT/b<b>/models``; score them with the goal-search proxy (``goal_search/offline.py``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from learning import first_episodes
from studies.models import train_models
from studies.table1 import _QUICK, _TRAINING, DESCENT


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--configs", nargs="+", default=["P2", "F2"])
    p.add_argument("--budgets", nargs="+", type=int, default=[0, 48, 96])
    p.add_argument("--models", nargs="+", default=["aem", "node"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--data", type=Path, required=True, help="a descent/run.py data/ folder (linked and cut)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    for b in args.budgets:
        out = args.out / f"b{b}"
        for config in args.configs:
            folder = out / "data" / config
            folder.mkdir(parents=True, exist_ok=True)
            for k in args.seeds:
                link = folder / f"seed{k}"
                if not link.is_symlink() and not link.exists():
                    link.symlink_to((args.data / config / f"seed{k}").resolve(), target_is_directory=True)
            if b:
                source = args.data / config / f"descent{DESCENT['seed']}"
                first_episodes(source, folder / f"descent{DESCENT['seed']}", b)
        data = dict(_QUICK["data"], image_size=_QUICK["image_size"], points_per_wavelength=_QUICK["ppw"])
        if b:
            data["descent"] = dict(DESCENT, episodes=b)
        else:
            data.pop("descent", None)
        print(
            train_models(
                out, args.configs, args.models, data=data, training=_TRAINING, seeds=args.seeds, workers=args.workers
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
