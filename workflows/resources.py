"""Resources: the storage root, Hydra configs, the results database and wandb, chosen per environment
in one mapping (`resources_for`)."""

from __future__ import annotations

import os
from pathlib import Path

import dagster as dg
from omegaconf import DictConfig

from dexbev.data.pipeline import DatasetPaths
from dexbev.names import check_name


class Storage(dg.ConfigurableResource):
    """Every artefact lives under one root; paths derived from partition keys are validated names."""

    root: str = "outputs/store"

    @property
    def path(self) -> Path:
        return Path(self.root)

    def dataset(self, name: str) -> DatasetPaths:
        return DatasetPaths(self.path, name)

    def training(self, experiment: str) -> Path:
        return self.path / "training" / check_name(experiment, "experiment")

    @property
    def results(self) -> Path:
        return self.path / "results"

    @property
    def trials(self) -> Path:
        """Real-robot trial logs (`*.jsonl`, one JSON object per trial) are dropped here."""
        return self.path / "trials"


class Hydra(dg.ConfigurableResource):
    """Configs composed from `conf/` (or `conf_dir`) with Hydra, plus overrides applied to every dataset/experiment."""

    conf_dir: str | None = None
    dataset_overrides: list[str] = []
    experiment_overrides: list[str] = []

    def dataset(self, name: str) -> DictConfig:
        from dexbev.config import load_dataset_config

        return load_dataset_config(name, self.dataset_overrides, self.conf)

    def experiment(self, name: str) -> DictConfig:
        from dexbev.config import load_experiment_config

        return load_experiment_config(name, self.experiment_overrides, self.conf)

    @property
    def conf(self) -> Path | None:
        return Path(self.conf_dir) if self.conf_dir else None


class ResultsDB(dg.ConfigurableResource):
    """The DuckDB file with one view per results table (written only by the `results_db` asset);
    by default `<storage>/results/results.duckdb`."""

    storage: Storage
    file: str | None = None

    @property
    def path(self) -> str:
        return self.file or str(self.storage.results / "results.duckdb")


class Wandb(dg.ConfigurableResource):
    """Experiment tracking with plain `wandb.init` (offline by default; dagster-wandb needs an API key)."""

    mode: str = "offline"
    project: str = "dexbev"
    dir: str = "outputs/wandb"

    def init(self, name: str, config: dict):
        import wandb

        Path(self.dir).mkdir(parents=True, exist_ok=True)
        return wandb.init(project=self.project, name=name, config=config, mode=os.environ.get("WANDB_MODE", self.mode),
                          dir=self.dir, reinit="finish_previous")


def resources_for(environment: str | None = None) -> dict:
    """The resources of an environment: `local` (default; what `make demo` runs with) or `smoke` (the smallest run).
    `results` (the DuckDB file) is derived from `storage` by `build_definitions`."""
    environment = environment or os.environ.get("DEXBEV_ENV", "local")
    storage = os.environ.get("DEXBEV_STORAGE", "outputs/store")
    common = {"storage": Storage(root=storage), "wandb": Wandb(dir=str(Path(storage) / "wandb"))}
    environments = {
        "local": {**common, "hydra": Hydra()},
        # The smallest end-to-end run (the slow e2e test): 2 demos per dataset, 20 steps, 1 episode per cell.
        "smoke": {**common, "hydra": Hydra(dataset_overrides=["source.n_episodes=2"],
                                           experiment_overrides=["train.steps=20", "eval.episodes=1"])},
    }
    if environment not in environments:
        raise ValueError(f"DEXBEV_ENV must be one of {sorted(environments)}, got {environment!r}")
    return environments[environment]
