"""Schedules: the nightly re-evaluation of every experiment's latest checkpoint, one run per condition."""

from __future__ import annotations

import dagster as dg

from assets.partitions import condition_partitions
from assets.sim_evaluation import evaluation_key


def nightly_evaluation(experiments: list[str]) -> dg.ScheduleDefinition:
    keys = [evaluation_key(e) for e in experiments]

    @dg.schedule(
        name="nightly_evaluation",
        cron_schedule="0 3 * * *",
        target=keys,
        default_status=dg.DefaultScheduleStatus.STOPPED,
        description="Re-evaluate the latest checkpoint of each experiment under every condition "
        "(one RunRequest per partition: a plain schedule on partitioned assets would emit none).",
    )
    def schedule(context: dg.ScheduleEvaluationContext):
        day = context.scheduled_execution_time.strftime("%Y-%m-%d")
        for key in keys:
            for condition in condition_partitions.get_partition_keys():
                yield dg.RunRequest(
                    run_key=f"{key.to_user_string()}:{condition}:{day}", partition_key=condition, asset_selection=[key]
                )

    return schedule
