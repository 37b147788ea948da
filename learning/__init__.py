"""learning: FDTD datasets, the AEM latent wave model, the NODE baseline and their training.

``generate_dataset`` writes random-policy episodes to HDF5 (resumable, joblib or Dask);
``WindowDataset`` serves windows of h actions; ``build_model("aem" | "aem_nopml" | "aem_nolayers" | "node", ...)``;
``train`` / ``load_model``. Every model offers ``predict(observation, state, actions, t0)``, the
protocol :mod:`control.mpc` plans over.
"""

from .aem import AEM, AEMNoLayers, AEMNoPML
from .datasets import dataset_files, first_episodes, generate_dataset, read_episode
from .latent import integrate_latent_wave
from .model import MODELS, PRESETS, LatentModel, build_model, parameter_count
from .node import NODE
from .train import load_model, train
from .windows import Normalization, WindowDataset

__all__ = [
    "generate_dataset",
    "dataset_files",
    "first_episodes",
    "read_episode",
    "WindowDataset",
    "Normalization",
    "AEM",
    "AEMNoPML",
    "AEMNoLayers",
    "NODE",
    "MODELS",
    "PRESETS",
    "LatentModel",
    "build_model",
    "parameter_count",
    "integrate_latent_wave",
    "train",
    "load_model",
]
