"""The resources the assets use: the storage root, Hydra configs, the results database and wandb.

They live beside the assets that use them; `workflows.resources.resources_for` chooses them per
environment, in one mapping.
"""

from __future__ import annotations

import os
from pathlib import Path

import dagster as dg
from omegaconf import DictConfig

from dexbev.names import check_name, check_storage_root
from dexbev.paths import DatasetPaths


class Storage(dg.ConfigurableResource):
    """Every artefact lives under one root; paths derived from partition keys are validated names."""

    root: str = "outputs/store"

    @property
    def path(self) -> Path:
        return check_storage_root(self.root)

    def dataset(self, cfg: DictConfig) -> DatasetPaths:
        """A dataset's paths from its config (``Hydra.dataset``): one that reads another's stores
        (``source.demos_of``) has their raw and aligned paths."""
        from dexbev.data.stages import dataset_paths

        return dataset_paths(self.path, cfg)

    def training(self, experiment: str) -> Path:
        return self.path / "training" / check_name(experiment, "experiment")

    @property
    def results(self) -> Path:
        return self.path / "results"

    @property
    def trials(self) -> Path:
        """Real-robot trial logs (`*.jsonl`, one JSON object per trial) are dropped here."""
        return self.path / "trials"


class Sharding(dg.ConfigurableResource):
    """How the data stages split a dataset into the executor's steps: ``episodes`` to a step (a sim source's seeds,
    the source's episodes, the cache's shards). It changes how a stage runs, never what it writes."""

    episodes: int = 25


class Hydra(dg.ConfigurableResource):
    """Configs composed from `conf/` (or `conf_dir`) with Hydra, plus overrides applied to every dataset/experiment."""

    conf_dir: str | None = None
    dataset_overrides: list[str] = []
    experiment_overrides: list[str] = []

    def dataset(self, name: str) -> DictConfig:
        from dexbev.data.checks import load_dataset_config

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
    quiet: bool = True  # wandb's own console lines off: the run's folder is in the asset's metadata

    def init(self, name: str, config: dict):
        import wandb

        Path(self.dir).mkdir(parents=True, exist_ok=True)
        return wandb.init(
            project=self.project,
            name=name,
            config=config,
            mode=os.environ.get("WANDB_MODE", self.mode),
            dir=self.dir,
            reinit="finish_previous",
            settings=wandb.Settings(quiet=self.quiet),
        )
