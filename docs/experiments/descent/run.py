"""Models trained on travel-hold plus descent data: the shipped recipe, the data steered by the measurement.

For each configuration: one descent dataset (``learning`` data policy ``descent``,
:class:`control.DescentPolicy`: 8 chains of a (1+1) evolution strategy on the measured steady signal,
4 for suppression and 4 for focus, from training-stream layouts of family 100; no model, no T-matrix,
no GBO), shared by the three training seeds; each seed's own travel-hold dataset (48 episodes,
family k: the shipped quick models' data, regenerated bit for bit); AEM and NODE trained on the two
joined with the shipped quick recipe (``studies.table1._TRAINING``: the same optimizer steps, so the
added data are the only change). The models are exported with their manifest to ``OUT/models``.

    python docs/experiments/descent/run.py --configs P2 P4 F2 --descent-episodes 192 --out ../descent

``--robot-encoder`` trains with another robot encoder (docs/experiments/relational: ``pairs``), and
``--data`` links an earlier run's ``data/`` folder into ``--out`` (its datasets reused, not regenerated).

Resumes: finished datasets and trainings are reused (``generate_dataset`` / ``train`` resume).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from studies.models import train_models
from studies.table1 import _QUICK, _TRAINING


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--configs", nargs="+", default=["P2", "P4", "F2"])
    p.add_argument("--models", nargs="+", default=["aem", "node"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--descent-episodes", type=int, default=192)
    p.add_argument("--descent-seed", type=int, default=100)
    p.add_argument("--chains", type=int, default=8)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--robot-encoder", default=_TRAINING["robot_encoder"])
    p.add_argument("--data", type=Path, help="an existing data/ folder to reuse (linked, per configuration)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    if args.data is not None:
        (args.out / "data").mkdir(parents=True, exist_ok=True)
        for config in args.configs:
            link = args.out / "data" / config
            if not link.exists():
                link.symlink_to((args.data / config).resolve(), target_is_directory=True)
    data = dict(
        _QUICK["data"],
        image_size=_QUICK["image_size"],
        points_per_wavelength=_QUICK["ppw"],
        descent=dict(
            episodes=args.descent_episodes, seed=args.descent_seed, chains=args.chains, tasks=["suppress", "focus"]
        ),
    )
    training = dict(_TRAINING, robot_encoder=args.robot_encoder)
    folder = train_models(
        args.out, args.configs, args.models, data=data, training=training, seeds=args.seeds, workers=args.workers
    )
    print(folder)


if __name__ == "__main__":
    main()
