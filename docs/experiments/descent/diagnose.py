"""Where the goal search on a P2 AEM trained on travel-hold + descent data ends, and why (hand diagnosis).

Prints the model's cold steady prediction against the T-matrix truth at the reference optimum, at
the descent chains' best suppression layout (holds.py's ``--out`` CSV) and along the search's moves
from test layouts 0-2 (offline.py's draws for training seed 0), then over 40 uniform layouts.

    python docs/experiments/descent/diagnose.py MODELS_FOLDER SEARCH_CURVE.csv > diagnose.txt
"""

import sys

import numpy as np
import pandas as pd
import torch

import control
from control.gbo import LayoutObjective
from control.goal import GoalSearch
from learning.checkpoints import load_model
from studies.optimum import SHIPPED

torch.set_num_threads(1)
m = load_model(sys.argv[1] + "/P2/aem-seed0.pt", config="P2")
rb = control.Robot("P2")
obj = LayoutObjective(rb, "suppress")
task = control.get_task("suppress")
gs = GoalSearch()


def pred(states):
    with torch.no_grad():
        return gs.steady_values(m, {"image": np.zeros((3, 64, 64), np.float32)}, np.atleast_2d(states), 0.0, 0, 1.0, rb)


ref = pd.read_csv(SHIPPED).set_index(["config", "task"])
opt = np.array([float(v) for v in ref.loc[("P2", "suppress"), "state"].split()])
print("opt", opt.round(2), "true", obj.value(opt), "pred", pred(opt))
s = pd.read_csv(sys.argv[2])
best = np.array([float(v) for v in s[(s.config == "P2") & (s.task == "suppress")].state.iloc[-1].split()])
print("ES best", best.round(2), "true", obj.value(best), "pred", pred(best))
for k in range(3):
    d0 = rb.config.initial_state(k, "test")
    with torch.no_grad():
        path = gs.path(m, task, rb, np.random.default_rng([k, 0, 0]), float(m.reference_energy), d0, 15)
    for d in path[1:]:
        print(k, d.round(2), "true %.1f pred %.1f" % (obj.value(d), pred(d)[0]))
# the model's predictions on uniform samples vs truth
rng = np.random.default_rng(5)
L = gs.layouts(rb, rng, 40)
tv = np.array([obj.value(d) for d in L])
pv = pred(L)
print(
    "uniform: spearman",
    pd.Series(tv).corr(pd.Series(pv), method="spearman"),
    "median pred/true",
    np.median(pv / tv),
    "min pred",
    pv.min(),
    "min true",
    tv.min(),
)
