"""The single entry point of the Dagster project: `dagster dev` and
`dagster asset materialize -m workflows.definitions`.

The executor and the automation sensor are declared here, once. Experiments are read from
`conf/experiment/` when the code location loads (a new experiment appears after a reload);
datasets are dynamic partitions kept in sync with `conf/dataset/` by the `dataset_configs` sensor.
"""

import functools
import os

import dagster as dg

from assets import (
    aligned_episodes,
    bev_cache,
    dataset_config,
    raw_episodes,
    real_robot_results,
    reports,
    results_db,
    tabletop_demo,
)
from assets.resources import ResultsDB, Sharding
from assets.sim_evaluation import evaluation_key, sim_evaluation_asset
from assets.training_run import training_key, training_run_asset
from workflows.resources import resources_for
from workflows.schedules import nightly_evaluation
from workflows.sensors import dataset_config_sensor, dead_run_sensor, trial_log_sensor


def build_definitions(environment: str | None = None, resources: dict | None = None) -> dg.Definitions:
    """The whole graph; ``resources`` replaces the environment's (tests point Hydra at another conf dir)."""
    resources = {**resources_for(environment), **(resources or {})}
    resources.setdefault("results", ResultsDB(storage=resources["storage"]))
    resources.setdefault("sharding", Sharding())
    hydra = resources["hydra"]
    from dexbev.config import experiment_names

    # DEXBEV_ARCHIVE=1 brings the archived experiments (conf/archive/experiment/) into the graph, to rerun one.
    archived = os.environ.get("DEXBEV_ARCHIVE") == "1"
    experiments = [hydra.experiment(name) for name in experiment_names(hydra.conf, archived)]
    per_experiment = [a for exp in experiments for a in (training_run_asset(exp), sim_evaluation_asset(exp))]
    upstream = [
        aligned_episodes.aligned_episodes.key,
        bev_cache.bev_cache.key,
        real_robot_results.real_robot_results.key,
    ]
    upstream += [k for exp in experiments for k in (training_key(exp.name), evaluation_key(exp.name))]
    nightly = [e.name for e in experiments if e.get("automation", "eager") != "on_demand"]  # on_demand: only when asked
    schedules = [nightly_evaluation(nightly, resources["storage"])] if nightly else []
    # DEXBEV_SENSORS=stopped starts `dagster dev` with automation paused (turn it on in the UI).
    status = (
        dg.DefaultSensorStatus.STOPPED
        if os.environ.get("DEXBEV_SENSORS") == "stopped"
        else dg.DefaultSensorStatus.RUNNING
    )
    return dg.Definitions(
        assets=[
            *dg.load_assets_from_modules(
                [tabletop_demo, dataset_config, raw_episodes, aligned_episodes, bev_cache, real_robot_results, reports]
            ),
            *per_experiment,
            results_db.results_db_asset(upstream),
        ],
        asset_checks=dg.load_asset_checks_from_modules([raw_episodes, aligned_episodes, bev_cache]),
        resources=resources,
        sensors=[
            dg.AutomationConditionSensorDefinition(
                "automation", target=dg.AssetSelection.all(), default_status=status, minimum_interval_seconds=30
            ),
            dataset_config_sensor(hydra, status),
            trial_log_sensor(resources["storage"], status),
            dead_run_sensor(status),
        ],
        schedules=schedules,
        executor=executor_for(os.environ.get("DEXBEV_EXECUTOR", "multiprocess")),
    )


def executor_for(name: str) -> dg.ExecutorDefinition:
    """`multiprocess` (default: 2 steps at a time, forkserver), `in_process`, or a scale-out executor
    (`celery`, `k8s`; their run config templates are in deploy/)."""
    if name == "multiprocess":
        # The forkserver imports workflows.preload (the graph built), so a step's process starts with it: 1-2 s
        # less for every step of a sharded stage.
        forkserver = {"forkserver": {"preload_modules": ["workflows.preload"]}}
        return dg.multiprocess_executor.configured({"max_concurrent": 2, "start_method": forkserver})
    if name == "in_process":
        return dg.in_process_executor
    packages = {"celery": ("dagster_celery", "celery_executor"), "k8s": ("dagster_k8s", "k8s_job_executor")}
    if name not in packages:
        raise ValueError(f"DEXBEV_EXECUTOR must be multiprocess, in_process, celery or k8s, got {name!r}")
    module, attr = packages[name]
    try:
        return getattr(__import__(module), attr)
    except ImportError as err:
        raise ImportError(
            f"DEXBEV_EXECUTOR={name} needs `pip install {module.replace('_', '-')}` "
            f"(run config template: deploy/executor-{name}.yaml)"
        ) from err


#: The environment variables the graph is built from (besides the config files).
GRAPH_ENV = (
    "DEXBEV_ENV",
    "DEXBEV_STORAGE",
    "DEXBEV_EXECUTOR",
    "DEXBEV_SENSORS",
    "DEXBEV_SHARD_EPISODES",
    "DEXBEV_CONF_DIR",
    "DEXBEV_ARCHIVE",
)


@dg.definitions
def defs() -> dg.Definitions:
    """The graph, built once per process for its environment and config files: every step's process loads it, and
    the multiprocess executor forks them from one that has (`workflows.preload`)."""
    from dexbev.config import conf_files

    return _built(tuple(os.environ.get(k) for k in GRAPH_ENV), tuple(conf_files()))


@functools.lru_cache(maxsize=4)
def _built(_environment: tuple, _conf_files: tuple) -> dg.Definitions:
    return build_definitions()
