"""`sim_evaluation/<experiment>`: closed-loop success of the experiment's latest checkpoint, per benchmark condition."""

import shutil

import dagster as dg
from omegaconf import DictConfig

from assets.lib import markdown_table
from assets.partitions import condition_partitions
from assets.resources import Hydra, Storage
from assets.training_run import evaluation_automation, experiment_pool, training_key
from dexbev.results import write_rows

GROUP = "experiments"


def evaluation_key(experiment: str) -> dg.AssetKey:
    return dg.AssetKey(["sim_evaluation", experiment])


def sim_evaluation_asset(exp: DictConfig) -> dg.AssetsDefinition:
    name = str(exp.name)

    @dg.asset(
        key=evaluation_key(name),
        group_name=GROUP,
        code_version="1",
        kinds={"mujoco"},
        partitions_def=condition_partitions,
        deps=[training_key(name)],
        automation_condition=evaluation_automation(exp),
        pool=experiment_pool(name),
        description=f"Closed-loop success of experiment '{name}' in the simulated benchmark, per condition.",
    )
    def sim_evaluation(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
        from dexbev.evaluation.runner import bev_frame_for, evaluate

        cfg = hydra.experiment(name)
        condition = context.partition_key

        def bev_for(dataset: str) -> dict:
            dataset_cfg = hydra.dataset(dataset)
            return bev_frame_for(dataset_cfg, storage.dataset(dataset_cfg).aligned)

        partition = f"{name}__{condition.replace('+', '_')}"
        # Each finished episode is kept here until the rows are written: a rerun after a crash runs only the rest.
        kept = storage.results / "sim_evaluation" / f".{partition}.episodes"
        checkpoint = str(storage.training(name) / "checkpoint.pt")
        rows = evaluate(cfg, checkpoint, condition, dataset_config=hydra.dataset, bev_for=bev_for, keep=kept)
        write_rows(storage.results, "sim_evaluation", partition, rows)
        shutil.rmtree(kept, ignore_errors=True)
        table = success_table(rows)
        return dg.MaterializeResult(
            metadata={
                "success_rate": sum(r["success"] for r in rows) / max(1, len(rows)),
                "episodes": len(rows),
                "success_table": markdown_table(table, ["robot", "condition", "episodes", "success_rate"]),
            }
        )

    return sim_evaluation


def success_table(rows: list[dict]) -> list[dict]:
    out = {}
    for r in rows:
        cell = out.setdefault(
            (r["robot"], r["condition"]),
            {"robot": r["robot"], "condition": r["condition"], "episodes": 0, "successes": 0},
        )
        cell["episodes"] += 1
        cell["successes"] += int(r["success"])
    return [{**c, "success_rate": c["successes"] / c["episodes"]} for c in out.values()]
