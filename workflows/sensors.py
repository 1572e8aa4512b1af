"""Sensors: `conf/dataset/` -> dataset partitions (and re-materialised configs), and the real-robot trial folder."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import dagster as dg

from assets.dataset_config import dataset_config
from assets.partitions import dataset_partitions
from assets.real_robot_results import real_robot_results


def dataset_hashes(hydra) -> dict[str, str]:
    """Config hash of every dataset in the config directory (a bad config is reported, not fatal)."""
    from dexbev.config import config_hash, dataset_names

    out = {}
    for name in dataset_names(hydra.conf):
        try:
            out[name] = config_hash(hydra.dataset(name))
        except Exception as err:  # one broken file must not stop the others from syncing
            out[name] = f"error: {err}"
    return out


def dataset_config_sensor(hydra, status=dg.DefaultSensorStatus.RUNNING) -> dg.SensorDefinition:
    @dg.sensor(name="dataset_configs", minimum_interval_seconds=30, default_status=status,
               asset_selection=[dataset_config],
               description="Adds and removes `dataset` partitions as files appear in conf/dataset/, and re-materialises "
                           "`dataset_config` for datasets whose resolved config (robot, calibration, BEV...) changed.")
    def dataset_configs(context: dg.SensorEvaluationContext) -> dg.SensorResult:
        before = json.loads(context.cursor) if context.cursor else {}
        now = dataset_hashes(hydra)
        valid = {n: h for n, h in now.items() if not h.startswith("error:")}
        existing = set(context.instance.get_dynamic_partitions(dataset_partitions.name))
        added = sorted(set(valid) - existing)
        removed = sorted(existing - set(now))
        changed = sorted(n for n, h in valid.items() if n in existing and n in before and before[n] != h)
        requests = []
        if added:
            requests.append(dataset_partitions.build_add_request(added))
        if removed:
            requests.append(dataset_partitions.build_delete_request(removed))
        for name, h in now.items():
            if h.startswith("error:"):
                context.log.warning(f"conf/dataset/{name}.yaml: {h}")
        return dg.SensorResult(
            run_requests=[dg.RunRequest(run_key=f"{n}:{valid[n]}", partition_key=n, asset_selection=[dataset_config.key])
                          for n in changed],
            dynamic_partitions_requests=requests,
            cursor=json.dumps(now, sort_keys=True),
        )

    return dataset_configs


def trial_log_sensor(storage, status=dg.DefaultSensorStatus.RUNNING) -> dg.SensorDefinition:
    @dg.sensor(name="real_robot_trials", minimum_interval_seconds=60, default_status=status,
               asset_selection=[real_robot_results],
               description="Re-reads the real-robot trial folder when a log file is added, changed or removed.")
    def real_robot_trials(context: dg.SensorEvaluationContext):
        folder = Path(storage.trials)
        state = {p.name: p.stat().st_mtime_ns for p in sorted(folder.glob("*.jsonl"))} if folder.exists() else {}
        if context.cursor and json.loads(context.cursor) == state:
            return dg.SkipReason(f"no change in {folder}")
        key = json.dumps(state, sort_keys=True)
        run_key = hashlib.sha256(key.encode()).hexdigest()[:16]
        return dg.SensorResult(run_requests=[dg.RunRequest(run_key=run_key, asset_selection=[real_robot_results.key])],
                               cursor=key)

    return real_robot_trials
