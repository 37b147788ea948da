"""A hand-written rule on near5t's test tasks (T-matrix): the far-corner pair, against each task's
optimum (memorizer.py's, read from its memorizer.csv).

Every near5t optimum of run.py's quick run (36 neighbour tasks) puts one cylinder in the corner of
the centre bounds farthest from the source and the other 2.77-2.79 m from it on the ray from that
corner to the source. The rule places them so (spacing ``--spacing``, default 2.78 m, the middle
of that range: read from training-free anchor tasks, none of them a test task) and reports each
test task's metric at the rule's layout over its optimum.

    python docs/experiments/suppress_transfer/rule.py --optima docs/experiments/suppress_transfer/memorizer.csv \
        --out /work/runs/suppress_transfer/rule
"""

import argparse
import importlib.util
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd

spec = importlib.util.spec_from_file_location("suppress_transfer_run", Path(__file__).with_name("run.py"))
run = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run)


def rule_state(source, bound: float, spacing: float) -> np.ndarray:
    """(x1, y1, x2, y2) m: the corner of [-bound, bound]^2 farthest from ``source``, and the point
    ``spacing`` from it towards the source."""
    corners = np.array([[sx * bound, sy * bound] for sx in (-1, 1) for sy in (-1, 1)])
    rear = corners[np.argmax(np.linalg.norm(corners - source, axis=1))]
    ray = (source - rear) / np.linalg.norm(source - rear)
    return np.concatenate([rear, rear + spacing * ray])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--family", default="near5t", choices=sorted(run.CANDIDATES))
    ap.add_argument("--optima", type=Path, required=True, help="memorizer.py's memorizer.csv")
    ap.add_argument("--spacing", type=float, default=2.78)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    fam = run.CANDIDATES[args.family][0]
    bound = run.CANDIDATES[args.family][1].center_bounds[1]
    optima = pd.read_csv(args.optima)
    rows = []
    for r in optima.itertuples():
        task = fam.get("test", int(r.test))
        state = rule_state(np.array(task.source, float), float(bound), args.spacing)
        metric = run.metric_at(args.family, run._encode(task), " ".join(repr(float(v)) for v in state))
        rows.append(dict(test=r.test, source=r.source, optimum=r.optimum, rule=metric, ratio=metric / r.optimum))
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "rule.csv", index=False)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=run.ROOT, capture_output=True, text=True).stdout.strip()
    lines = [
        f"far-corner rule (spacing {args.spacing} m, bounds +-{bound}) on family {args.family}'s test tasks at commit "
        f"{commit}; optima from {args.optima.name}",
        "test | ratio (the rule's metric over the optimum)",
    ]
    lines += [f"{r.test:4d} | {r.ratio:.3f}" for r in table.itertuples()]
    lines.append(
        f"median {table.ratio.median():.3f}, mean {table.ratio.mean():.3f}, min {table.ratio.min():.3f}, "
        f"max {table.ratio.max():.3f}"
    )
    (args.out / "rule.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
