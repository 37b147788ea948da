"""Costs of active-rounds runs, from their folders: each round's data generation (``dataset.json``'s
``generation_wall_s``) and each fine-tuning's epochs (the checkpoint's history, ``seconds``).

    python docs/experiments/active_rounds/costs.py ../active ../longer ../logw > costs.txt
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch


def main():
    for run in map(Path, sys.argv[1:]):
        gen = [json.loads(p.read_text())["generation_wall_s"] for p in sorted(run.glob("data/**/dataset.json"))]
        if gen:
            print(f"{run}: data of a round (16 episodes, one worker) {np.mean(gen):.0f} s mean over {len(gen)}")
        fits = {}
        for ck in sorted(run.glob("training/**/last.pt")):
            name = "aem" if "/aem/" in str(ck) else "node"
            hist = torch.load(ck, map_location="cpu", weights_only=False)["history"]
            fits.setdefault(name, []).append(sum(h["seconds"] for h in hist))
        for name, s in sorted(fits.items()):
            print(
                f"{run}: {name} fine-tuning of 4 epochs {np.mean(s):.0f} s mean over {len(s)} (range {min(s):.0f}-{max(s):.0f})"
            )


if __name__ == "__main__":
    main()
