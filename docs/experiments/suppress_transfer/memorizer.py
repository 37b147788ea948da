"""The memorizer on a candidate family's own test tasks (T-matrix): each of the family's 8 test
tasks' metric at the optimum of its nearest training task over its own optimum (each optimum the
best of ``starts`` GBO starts from the validation layout stream, polished from the other's best
layout), as run.py's transfer ratio but at the family's real test-to-training distances.

    python docs/experiments/suppress_transfer/memorizer.py --family near5t --out /work/runs/suppress_transfer/memorizer
"""

import argparse
import importlib.util
import json
import subprocess
import zlib
from pathlib import Path

import pandas as pd

spec = importlib.util.spec_from_file_location("suppress_transfer_run", Path(__file__).with_name("run.py"))
run = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run)


def _path(out: Path, job: dict) -> Path:
    kind = "s" if job["initial"] is None else f"p{zlib.crc32(job['initial'].encode()):08x}_"
    return out / "starts" / f"{job['family']}_{job['stream']}{job['index']:02d}_{kind}{job['start']:02d}.json"


def main() -> None:
    from studies.generalization import cached_map

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--family", default="near5t", choices=sorted(run.CANDIDATES))
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    out = args.out
    (out / "starts").mkdir(parents=True, exist_ok=True)
    fam = run.CANDIDATES[args.family][0]
    pairs = [(i, t, *fam.nearest(t, "train")) for i, t in enumerate(fam.tasks("test"))]
    tasks = {("test", i): t for i, t, _, _ in pairs}
    tasks.update({("train", j): fam.get("train", j) for _, _, j, _ in pairs})

    def job(key, start, initial=None):
        return dict(
            family=args.family, stream=key[0], index=key[1], task=run._encode(tasks[key]), start=start, initial=initial
        )

    def best(key, jobs):
        rows = [json.loads(_path(out, j).read_text()) for j in jobs if (j["stream"], j["index"]) == key]
        return min(rows, key=lambda r: r["metric"])

    jobs = [job(k, s) for k in tasks for s in range(args.starts)]
    cached_map(run.run_start, jobs, lambda j: _path(out, j), args.workers, "GBO starts")
    first = {k: best(k, jobs) for k in tasks}
    polish = []
    for i, _, j, _ in pairs:  # each test task from its training task's best, and back
        polish.append(job(("test", i), 0, first[("train", j)]["state"]))
        polish.append(job(("train", j), i, first[("test", i)]["state"]))
    cached_map(run.run_start, polish, lambda j: _path(out, j), args.workers, "polish starts")
    final = {k: best(k, jobs + polish) for k in tasks}
    rows = []
    for i, t, j, d in pairs:
        own = final[("test", i)]["metric"]
        kept = run.metric_at(args.family, run._encode(t), final[("train", j)]["state"])
        rows.append(
            dict(
                test=i,
                train=j,
                distance=d,
                source=" ".join(f"{v:.3f}" for v in t.source),
                optimum=own,
                memorizer=kept,
                ratio=kept / own,
            )
        )
    table = pd.DataFrame(rows)
    table.to_csv(out / "memorizer.csv", index=False)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=run.ROOT, capture_output=True, text=True).stdout.strip()
    lines = [
        f"memorizer on family {args.family}'s 8 test tasks at commit {commit} ({args.starts} starts per task + polish)",
        "test | nearest training task | distance m | ratio (the training optimum on the test task over its own)",
    ]
    lines += [f"{r.test:4d} | {r.train:21d} | {r.distance:10.2f} | {r.ratio:.3f}" for r in table.itertuples()]
    lines.append(
        f"median {table.ratio.median():.3f}, mean {table.ratio.mean():.3f}, min {table.ratio.min():.3f}, "
        f"max {table.ratio.max():.3f}"
    )
    (out / "memorizer.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
