"""learning: FDTD datasets, the AEM latent wave model, the NODE baseline and their training; SAC.

``generate_dataset`` writes a data policy's episodes to HDF5 (resumable, joblib or Dask);
``WindowDataset`` serves windows of h actions; ``build_model("aem" | "aem_nopml" | "aem_nolayers" | "node", ...)``;
``train`` / ``load_model``. Every model offers ``predict(observation, state, actions, t0)``, the
protocol :mod:`control.mpc` plans over.

The modules form one directed graph: ``latent``, ``encoders`` -> ``model`` (the shared base and
its ``Normalization``) -> ``aem``, ``node`` -> ``checkpoints`` (the model kinds, the format, the
loader) -> ``training``; ``datasets`` (the HDF5 format) -> ``windows`` -> ``training``;
``datasets`` + ``checkpoints`` + :mod:`control` -> ``generation``; :mod:`control` -> ``sac`` (the
model-free baseline: ``train_sac``, ``SACPolicy``, ``SACConfig``). Names are imported on first use,
so ``from learning import load_model`` loads neither the trainer, h5py nor the environment.
"""

from common.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "generate_dataset": "generation",
        "POLICIES": "generation",
        "dataset_files": "datasets",
        "first_episodes": "datasets",
        "read_episode": "datasets",
        "read_holds": "datasets",
        "read_task": "datasets",
        "WindowDataset": "windows",
        "Normalization": "model",
        "AEM": "aem",
        "AEMNoPML": "aem",
        "AEMNoLayers": "aem",
        "NODE": "node",
        "MODELS": "checkpoints",
        "PRESETS": "model",
        "LatentModel": "model",
        "build_model": "checkpoints",
        "load_model": "checkpoints",
        "parameter_count": "model",
        "integrate_latent_wave": "latent",
        "train": "training",
        "TrainConfig": "training",
        "SACConfig": "sac",
        "SACPolicy": "sac",
        "train_sac": "sac",
    },
)
