"""The first 30 optimizer steps of a fresh quick run (P2, seed 0, the shipped options) with and without the
warm-up: the loss on one fixed batch of 32 windows before each step.

    python docs/experiments/warmup/spike.py P2 aem 0 > spike.txt   (and 50)
"""

import importlib
import json
import sys
import tempfile
from pathlib import Path

import torch
from torch.utils.data import DataLoader, Subset

from learning.training import split_episodes
from learning.windows import WindowDataset

tr = importlib.import_module("learning.training")
sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import KEEP, SHIPPED_RUNS  # noqa: E402  (the runs and options of run.py)

torch.set_num_threads(2)
config, model, warm = sys.argv[1], sys.argv[2], int(sys.argv[3])
src = json.loads((SHIPPED_RUNS / config / model / "seed0" / "config.json").read_text())
keep = {k: src[k] for k in KEEP}
cfg = tr.TrainConfig(model=model, seed=0, warmup=warm, **keep)
full = WindowDataset(src["data"], horizon=cfg.horizon)
tr_eps, va_eps = split_episodes(full.episodes(), cfg.val_fraction, cfg.seed)
train_set = WindowDataset(src["data"], horizon=cfg.horizon, episodes=tr_eps)
run = tr._fresh(cfg, Path(tempfile.mkdtemp()), full.spec, train_set)
net, opt, sched, gen = run.net, run.opt, run.sched, run.windows
g = torch.Generator().manual_seed(5)
fixed = next(
    iter(DataLoader(Subset(train_set, torch.randint(len(train_set), (32,), generator=g).tolist()), batch_size=32))
)
picks = torch.randint(len(train_set), (30 * 16,), generator=gen).tolist()
out = []
for i, b in enumerate(DataLoader(Subset(train_set, picks), batch_size=16)):
    with torch.no_grad():
        out.append(round(float(tr._loss(net, fixed, "cpu", run.norm)), 3))
    loss = tr._loss(net, b, "cpu", run.norm, cfg.cold_fraction, cfg.scored_from, gen, cfg.log_weight)
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
    opt.step()
    sched.step()
print(config, model, warm, out)
