"""Per-experiment assets, built from `conf/experiment/`: `training_run/<experiment>` depends on exactly the
`bev_cache` partitions the experiment lists; `sim_evaluation/<experiment>` is partitioned by benchmark condition."""


import dagster as dg
from omegaconf import DictConfig, OmegaConf

from assets.datasets import bev_cache
from assets.lib import DATA_STAGE, markdown_table, png_markdown
from assets.partitions import condition_partitions
from dexbev.results import write_rows
from workflows.resources import Hydra, Storage, Wandb

GROUP = "experiments"


def training_key(experiment: str) -> dg.AssetKey:
    return dg.AssetKey(["training_run", experiment])


def evaluation_key(experiment: str) -> dg.AssetKey:
    return dg.AssetKey(["sim_evaluation", experiment])


def experiment_assets(exp: DictConfig) -> list[dg.AssetsDefinition]:
    """The training and evaluation assets of one experiment config."""
    name = str(exp.name)
    automation = DATA_STAGE if exp.get("automation", "eager") == "eager" else None

    @dg.asset(
        key=training_key(name), group_name=GROUP, code_version="1", kinds={"pytorch", "wandb"}, automation_condition=automation,
        deps=[dg.AssetDep(bev_cache, partition_mapping=dg.SpecificPartitionsPartitionMapping(list(exp.datasets)))],
        description=f"Train the policy of experiment '{name}' on the BEV caches of {list(exp.datasets)}.",
    )
    def training_run(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage, wandb: Wandb) -> dg.MaterializeResult:
        from dexbev.train import train, train_distributed

        cfg = hydra.experiment(name)
        caches = [storage.dataset(d).cache for d in cfg.datasets]
        if int(cfg.train.get("nproc_per_node", 1)) > 1:  # data-parallel: torchrun, rank 0 writes the outputs
            result = train_distributed(name, hydra.experiment_overrides, caches, storage.training(name),
                                       int(cfg.train.nproc_per_node), hydra.conf)
        else:
            run = wandb.init(name, OmegaConf.to_container(cfg, resolve=True))
            try:
                result = train(cfg, caches, storage.training(name), wandb_run=run)
            finally:
                run.finish()
        write_rows(storage.results, "training", name, [{
            "experiment": name, "steps": len(result["losses"]), "final_loss": result["final_loss"], "first_loss": result["losses"][0],
            "samples": result["samples"], "seconds": result["seconds"], "checkpoint": result["checkpoint"],
            "datasets": ",".join(cfg.datasets),
        }])
        return dg.MaterializeResult(metadata={
            "final_loss": result["final_loss"], "first_loss": result["losses"][0], "steps": len(result["losses"]),
            "samples": result["samples"], "seconds": result["seconds"], "checkpoint": dg.MetadataValue.path(result["checkpoint"]),
            "loss_curve": png_markdown(storage.training(name) / "loss_curve.png", "loss curve"),
        })

    @dg.asset(
        key=evaluation_key(name), group_name=GROUP, code_version="1", kinds={"mujoco"}, partitions_def=condition_partitions,
        deps=[training_key(name)], automation_condition=automation,
        description=f"Closed-loop success of experiment '{name}' in the simulated benchmark, per condition.",
    )
    def sim_evaluation(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
        from dexbev.evaluate import evaluate

        cfg = hydra.experiment(name)
        condition = context.partition_key
        rows = evaluate(cfg, str(storage.training(name) / "checkpoint.pt"), condition)
        write_rows(storage.results, "sim_evaluation", f"{name}__{condition.replace('+', '_')}", rows)
        table = success_table(rows)
        return dg.MaterializeResult(metadata={
            "success_rate": sum(r["success"] for r in rows) / max(1, len(rows)), "episodes": len(rows),
            "success_table": markdown_table(table, ["robot", "condition", "episodes", "success_rate"]),
        })

    return [training_run, sim_evaluation]


def success_table(rows: list[dict]) -> list[dict]:
    out = {}
    for r in rows:
        cell = out.setdefault((r["robot"], r["condition"]), {"robot": r["robot"], "condition": r["condition"], "episodes": 0, "successes": 0})
        cell["episodes"] += 1
        cell["successes"] += int(r["success"])
    return [{**c, "success_rate": c["successes"] / c["episodes"]} for c in out.values()]
