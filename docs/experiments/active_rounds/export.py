"""Package fine-tuned checkpoints of an active-rounds run as a models folder (``MANIFEST.json``), so
that ``python -m studies table1 --models DIR`` runs MPC with them.

    python docs/experiments/active_rounds/export.py ../longer same_data2 ../longer_models --configs P2
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from studies.models import export_models

SHIPPED = Path(__file__).resolve().parents[3] / "studies" / "checkpoints" / "quick"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run", type=Path, help="an active-rounds --out folder")
    p.add_argument("variant", help="e.g. same_data2 or active2")
    p.add_argument("dest", type=Path)
    p.add_argument("--configs", nargs="+", default=["P1", "P2", "P4", "F2"])
    p.add_argument("--models", nargs="+", default=["aem"])
    args = p.parse_args()
    manifest = json.loads((SHIPPED / "MANIFEST.json").read_text())["models"]
    runs = {}
    for e in manifest.values():
        if e["config"] in args.configs and e["model"] in args.models:
            folder = args.run / "training" / e["config"] / e["model"] / f"seed{e['training_seed']}" / args.variant
            runs[(e["config"], e["model"], int(e["training_seed"]))] = (folder, e["training"]["data"])
    notes = (
        f"the shipped quick models fine-tuned by docs/experiments/active_rounds/run.py ({args.variant} of {args.run})"
    )
    print(export_models(runs, args.dest, notes=notes))


if __name__ == "__main__":
    main()
