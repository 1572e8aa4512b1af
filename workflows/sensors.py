"""Sensors: `conf/dataset/` -> dataset partitions (and re-materialised configs), and the real-robot trial folder."""

from __future__ import annotations

import json
from pathlib import Path

import dagster as dg

from assets.dataset_config import dataset_config
from assets.partitions import dataset_partitions
from assets.real_robot_results import real_robot_results
from dexbev.io import pid_alive


def dataset_hashes(hydra) -> dict[str, str]:
    """Version of every dataset in the config directory: the chained hash of its stages (the config sections
    each stage reads, and its source files' fingerprint); a bad config is reported, not fatal. A dataset with
    `automation: on_demand` is marked so (``on_demand:<hash>``): the sensor tracks it only once someone adds its
    partition."""
    from dexbev.config import dataset_names
    from dexbev.data.stages import dataset_version

    out = {}
    for name in dataset_names(hydra.conf):
        try:
            cfg = hydra.dataset(name)
            on_demand = cfg.get("automation", "eager") == "on_demand"
            out[name] = ("on_demand:" if on_demand else "") + dataset_version(cfg)
        except Exception as err:  # one broken file must not stop the others from syncing
            out[name] = f"error: {err}"
    return out


def dataset_config_sensor(hydra, status=dg.DefaultSensorStatus.RUNNING) -> dg.SensorDefinition:
    @dg.sensor(
        name="dataset_configs",
        minimum_interval_seconds=30,
        default_status=status,
        asset_selection=[dataset_config],
        description="Adds and removes `dataset` partitions as files appear in conf/dataset/, and re-materialises "
        "`dataset_config` for datasets whose stage hashes changed: the config a stage reads (robot, "
        "calibration, BEV...) or the source files (episodes appended, logs replaced, calibration "
        "files edited). An edit that changes no stage's hash triggers nothing. Datasets marked "
        "`automation: on_demand` (the 100-demo ones: hours of CPU) get no partition from the sensor; once you "
        "add one (the UI's materialize dialog, or `python -m workflows.track <dataset>`), it is tracked too.",
    )
    def dataset_configs(context: dg.SensorEvaluationContext) -> dg.SensorResult:
        before = json.loads(context.cursor) if context.cursor else {}
        now = dataset_hashes(hydra)
        existing = set(context.instance.get_dynamic_partitions(dataset_partitions.name))
        valid = {n: h for n, h in now.items() if not h.startswith("error:")}
        tracked = {n for n, h in valid.items() if not h.startswith("on_demand:") or n in existing}
        added = sorted(tracked - existing)
        removed = sorted(existing - set(now))
        changed = sorted(n for n in tracked & existing if n in before and _version(before[n]) != _version(valid[n]))
        requests = []
        if added:
            requests.append(dataset_partitions.build_add_request(added))
        if removed:
            requests.append(dataset_partitions.build_delete_request(removed))
        for name, h in now.items():
            if h.startswith("error:"):
                context.log.warning(f"conf/dataset/{name}.yaml: {h}")
        return dg.SensorResult(
            run_requests=[
                dg.RunRequest(
                    run_key=f"{n}:{_version(valid[n])}", partition_key=n, asset_selection=[dataset_config.key]
                )
                for n in changed
            ],
            dynamic_partitions_requests=requests,
            cursor=json.dumps(now, sort_keys=True),
        )

    return dataset_configs


def _version(marked: str) -> str:
    return marked.removeprefix("on_demand:")


def trial_log_sensor(storage, status=dg.DefaultSensorStatus.RUNNING) -> dg.SensorDefinition:
    @dg.sensor(
        name="real_robot_trials",
        minimum_interval_seconds=60,
        default_status=status,
        asset_selection=[real_robot_results],
        description="Re-reads the real-robot trial folder (*.jsonl, *.csv) when a log is added, edited or removed; "
        "only `real_robot_results` runs, and `results_db` refreshes after it.",
    )
    def real_robot_trials(context: dg.SensorEvaluationContext):
        from dexbev.results.trials import folder_state

        folder = Path(storage.trials)
        state = folder_state(folder)
        if context.cursor == state:
            return dg.SkipReason(f"no change in {folder}")
        if state == _recorded_logs_state(context.instance):  # e.g. `make demo` read these logs before the UI started
            return dg.SensorResult(run_requests=[], cursor=state)
        return dg.SensorResult(
            run_requests=[dg.RunRequest(run_key=state, asset_selection=[real_robot_results.key])], cursor=state
        )

    return real_robot_trials


def _recorded_logs_state(instance: dg.DagsterInstance) -> str | None:
    """The trial folder's state the latest `real_robot_results` was read from (its `logs_state` metadata)."""
    from assets.real_robot_results import LOGS_STATE

    event = instance.get_latest_materialization_event(real_robot_results.key)
    entry = event.asset_materialization.metadata.get(LOGS_STATE) if event and event.asset_materialization else None
    return getattr(entry, "value", None)


def run_worker_pids(instance: dg.DagsterInstance, run_id: str) -> list[int]:
    """The processes a run's engine events name: the run worker (`Started process for run`) and the
    multiprocess executor's parent (the CLI's own process for `dagster asset materialize`)."""
    pids = []
    for record in instance.get_records_for_run(run_id, of_type=dg.DagsterEventType.ENGINE_EVENT).records:
        event = record.event_log_entry.dagster_event
        pid = (event.engine_event_data.metadata or {}).get("pid") if event else None
        if pid is not None:
            pids.append(int(pid.value))
    return pids


def mark_dead_runs_failed(instance: dg.DagsterInstance, grace_s: float = 30.0) -> list[str]:
    """Runs still STARTED whose every run-worker process has exited (a `kill -9`, an OOM kill) are reported
    failed; returns their ids. Only meaningful on a single-host instance, where the pids are this host's."""
    import time

    failed = []
    for record in instance.get_run_records(dg.RunsFilter(statuses=[dg.DagsterRunStatus.STARTED])):
        run = record.dagster_run
        started = record.start_time or record.create_timestamp.timestamp()
        pids = run_worker_pids(instance, run.run_id)
        if not pids or time.time() - started < grace_s or any(pid_alive(p) for p in pids):
            continue
        instance.report_run_failed(
            run,
            f"the run's worker processes {sorted(set(pids))} are gone (killed?); marked failed by the dead_runs sensor",
        )
        failed.append(run.run_id)
    return failed


def dead_run_sensor(status=dg.DefaultSensorStatus.RUNNING) -> dg.SensorDefinition:
    @dg.sensor(
        name="dead_runs",
        minimum_interval_seconds=60,
        default_status=status,
        description="Marks runs failed whose worker process died without a word (SIGKILL, OOM): with the default "
        "run launcher, Dagster's own run monitoring cannot check a worker's health. Local (SQLite) "
        "instances only, where a run's pids are this host's.",
    )
    def dead_runs(context: dg.SensorEvaluationContext):
        from dagster._core.storage.runs import SqliteRunStorage

        if not isinstance(context.instance.run_storage, SqliteRunStorage):
            return dg.SkipReason(
                "not a single-host (SQLite) instance: run monitoring of the deployment's launcher applies"
            )
        failed = mark_dead_runs_failed(context.instance)
        return dg.SkipReason(f"marked {len(failed)} dead run(s) failed: {failed}" if failed else "no dead runs")

    return dead_runs
