"""`training_run/<experiment>`: one asset per `conf/experiment/` file, on exactly the `bev_cache` partitions
it lists."""

from pathlib import Path

import dagster as dg
from omegaconf import DictConfig, OmegaConf

from assets.bev_cache import bev_cache
from assets.lib import DATA_STAGE, png_markdown
from assets.resources import Hydra, Storage, Wandb
from dexbev.config import TrainConfig
from dexbev.results import write_rows

GROUP = "experiments"


def training_key(experiment: str) -> dg.AssetKey:
    return dg.AssetKey(["training_run", experiment])


def experiment_pool(experiment: str) -> str:
    """The concurrency pool of an experiment's training and evaluation assets: one step at a time across runs where
    the instance limits pools (deploy/dagster-postgres.yaml's `concurrency.pools.default_limit`)."""
    return f"experiment/{experiment}"


def automation_for(exp: DictConfig):
    """`automation: eager` (retrain when a listed cache is rebuilt) or `on_demand` (only when asked).

    Retraining is keyed on data versions upstream: the `dataset_configs` sensor re-materialises a dataset
    only when one of its stage hashes changes (``dataset_version``), so a config edit that changes no
    stage's hash retrains nothing. (Dagster's own `data_version_changed` is not used: in Dagster 1.13 it
    ignores data versions, "temporarily disabled" in `CachingInstanceQueryer`.)"""
    return DATA_STAGE if exp.get("automation", "eager") == "eager" else None


def evaluation_automation(exp: DictConfig):
    """An eager experiment's evaluations follow `automation_for`; an on-demand one's run when a new checkpoint
    lands (its training materialised by hand), and not on code changes: hours of CPU are never spent unasked."""
    return automation_for(exp) or dg.AutomationCondition.eager().with_label("eager (on a new checkpoint)")


def training_run_asset(exp: DictConfig) -> dg.AssetsDefinition:
    name = str(exp.name)

    @dg.asset(
        key=training_key(name),
        group_name=GROUP,
        code_version="2",
        kinds={"pytorch", "wandb"},
        automation_condition=automation_for(exp),
        pool=experiment_pool(name),
        deps=[dg.AssetDep(bev_cache, partition_mapping=dg.SpecificPartitionsPartitionMapping(list(exp.datasets)))],
        description=f"Train the policy of experiment '{name}' on the BEV caches of {list(exp.datasets)}.",
    )
    def training_run(
        context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage, wandb: Wandb
    ) -> dg.MaterializeResult:
        from dexbev.train import train_distributed, train_experiment
        from dexbev.train.experiment import restore_run

        cfg = hydra.experiment(name)
        wandb_dir = None
        if cfg.get("restore_from"):  # a committed run, copied: no data, no training
            result = restore_run(cfg, storage.training(name))
        elif TrainConfig.of(cfg).nproc_per_node > 1:  # data-parallel: torchrun, rank 0 writes the outputs
            result = train_distributed(
                name,
                hydra.experiment_overrides,
                storage.path,
                storage.training(name),
                TrainConfig.of(cfg).nproc_per_node,
                hydra.conf,
            )
        else:
            run = wandb.init(name, OmegaConf.to_container(cfg, resolve=True))
            wandb_dir = str(Path(run.dir).parent)
            try:
                datasets = [storage.dataset(hydra.dataset(d)) for d in cfg.datasets]
                result = train_experiment(cfg, datasets, storage.training(name), wandb_run=run)
            finally:
                run.finish()
        write_rows(
            storage.results,
            "training",
            name,
            [
                {
                    "experiment": name,
                    "steps": len(result["losses"]),
                    "final_loss": result["final_loss"],
                    "first_loss": result["losses"][0],
                    "samples": result["samples"],
                    "seconds": result["seconds"],
                    "checkpoint": result["checkpoint"],
                    "datasets": ",".join(cfg.datasets),
                }
            ],
        )
        return dg.MaterializeResult(
            metadata={
                "final_loss": result["final_loss"],
                "first_loss": result["losses"][0],
                "steps": len(result["losses"]),
                "samples": result["samples"],
                "seconds": result["seconds"],
                "checkpoint": dg.MetadataValue.path(result["checkpoint"]),
                "loss_curve": png_markdown(storage.training(name) / "loss_curve.png", "loss curve"),
                "reused": bool(result.get("reused", False)),
                "stopped_early": bool(result.get("stopped_early", False)),
                **(
                    {"restored_from": result["restored_from"], "sha256": result["sha256"]} if "sha256" in result else {}
                ),
                **({"wandb": dg.MetadataValue.path(wandb_dir)} if wandb_dir else {}),
            }
        )

    return training_run
