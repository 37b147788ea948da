"""``python -m learning generate --config R --out DIR [--quick | --full] [--episodes N] [--seed S]
[--workers W] [--scheduler ADDRESS] [--image-size S] [--ppw P] [--stream train|validation|test]
[--policy travel_hold|random|descent [--tasks T ...] [--chains C] [--descent KEY=VALUE ...]]``:
FDTD episodes to HDF5 (resumable: run the same command again after an interruption).
Layouts and actions come from the named stream (default ``train``; ``test`` only for episodes that
evaluate a model)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .datasets import generate_dataset

SIZES = {"quick": dict(episodes=48, image_size=64, ppw=12.0), "full": dict(episodes=400, image_size=128, ppw=20.0)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", required=True)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--quick", action="store_const", dest="size", const="quick")
    ap.add_argument("--full", action="store_const", dest="size", const="full")
    ap.add_argument("--episodes", type=int)
    ap.add_argument("--image-size", type=int)
    ap.add_argument("--ppw", type=float)
    ap.add_argument("--seed", type=int, default=0, help="family of the stream's layouts and actions")
    ap.add_argument("--stream", default="train", help="layout and action stream: train, validation or test")
    ap.add_argument("--policy", default="travel_hold", help="data policy: travel_hold, random or descent")
    ap.add_argument(
        "--tasks", nargs="+", default=["suppress", "focus"], help="descent: chain c improves tasks[c % len]"
    )
    ap.add_argument("--chains", type=int, default=None, help="descent: chains (episode e continues chain e % chains)")
    ap.add_argument(
        "--descent",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="descent settings: hold, measure, warmup, patience (actions), step, min_step, max_step (shares of the width)",
    )
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (or $WAVECONTROL_SCHEDULER)")
    args = ap.parse_args(argv)
    size = SIZES[args.size or "quick"]
    options = None
    if args.policy == "descent":
        options = dict(tasks=args.tasks, chains=args.chains if args.chains is not None else 2)
        for item in args.descent:
            key, sep, value = item.partition("=")
            if not sep:
                ap.error(f"--descent takes KEY=VALUE settings; got {item!r}")
            options[key] = float(value) if key in ("step", "min_step", "max_step") else int(value)
    elif args.chains is not None or args.descent:
        ap.error("--chains and --descent are settings of --policy descent")
    shards = generate_dataset(
        args.config,
        args.out,
        args.episodes or size["episodes"],
        seed=args.seed,
        image_size=args.image_size or size["image_size"],
        points_per_wavelength=args.ppw or size["ppw"],
        workers=args.workers,
        scheduler=args.scheduler,
        stream=args.stream,
        policy=args.policy,
        policy_options=options,
    )
    print("\n".join(str(s) for s in shards))


if __name__ == "__main__":
    main()
