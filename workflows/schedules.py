"""Schedules: the nightly re-evaluation of every experiment's latest checkpoint, one run per condition."""

from __future__ import annotations

import dagster as dg

from assets.partitions import condition_partitions
from assets.sim_evaluation import evaluation_key


def nightly_evaluation(experiments: list[str], storage) -> dg.ScheduleDefinition:
    """Every condition of each listed experiment that has a checkpoint in ``storage`` at the tick (the latest:
    the training asset replaces it in place); experiments with none yet are skipped and named."""
    keys = {e: evaluation_key(e) for e in experiments}

    @dg.schedule(
        name="nightly_evaluation",
        cron_schedule="0 3 * * *",
        target=list(keys.values()),
        default_status=dg.DefaultScheduleStatus.STOPPED,
        description="Re-evaluate the latest checkpoint of each eager experiment under every condition "
        "(one RunRequest per partition: a plain schedule on partitioned assets would emit none); experiments "
        "with no checkpoint yet are skipped.",
    )
    def schedule(context: dg.ScheduleEvaluationContext):
        day = context.scheduled_execution_time.strftime("%Y-%m-%d")
        untrained = [e for e in keys if not (storage.training(e) / "checkpoint.pt").is_file()]
        if untrained:
            context.log.info(f"no checkpoint yet, not evaluated: {untrained}")
        requests = [
            dg.RunRequest(
                run_key=f"{key.to_user_string()}:{condition}:{day}",
                partition_key=condition,
                asset_selection=[key],
                tags={"dexbev/experiment": experiment},  # one run per experiment at a time (deploy/dagster.yaml)
            )
            for experiment, key in keys.items()
            if experiment not in untrained
            for condition in condition_partitions.get_partition_keys()
        ]
        return requests or dg.SkipReason(f"no experiment has a checkpoint yet: {untrained}")

    return schedule
