"""The single entry point of the Dagster project: `dagster dev` and `dagster asset materialize -m workflows.definitions`.

The executor and the automation sensor are declared here, once. Experiments are read from
`conf/experiment/` when the code location loads (a new experiment appears after a reload);
datasets are dynamic partitions kept in sync with `conf/dataset/` by the `dataset_configs` sensor.
"""

import dagster as dg

from assets import datasets, demo, results
from assets.experiments import evaluation_key, experiment_assets, training_key
from workflows.resources import ResultsDB, resources_for
from workflows.schedules import nightly_evaluation
from workflows.sensors import dataset_config_sensor, trial_log_sensor


def build_definitions(environment: str | None = None, resources: dict | None = None) -> dg.Definitions:
    """The whole graph; ``resources`` replaces the environment's (tests point Hydra at another conf dir)."""
    resources = {**resources_for(environment), **(resources or {})}
    resources.setdefault("results", ResultsDB(storage=resources["storage"]))
    hydra = resources["hydra"]
    from dexbev.config import experiment_names

    experiments = [hydra.experiment(name) for name in experiment_names(hydra.conf)]
    per_experiment = [a for exp in experiments for a in experiment_assets(exp)]
    upstream = [datasets.aligned_episodes.key, datasets.bev_cache.key, results.real_robot_results.key]
    upstream += [k for exp in experiments for k in (training_key(exp.name), evaluation_key(exp.name))]
    schedules = [nightly_evaluation([e.name for e in experiments])] if experiments else []
    return dg.Definitions(
        assets=[*dg.load_assets_from_modules([demo]), *datasets.ASSETS, *per_experiment, results.real_robot_results,
                results.results_db_asset(upstream)],
        asset_checks=datasets.CHECKS,
        resources=resources,
        sensors=[
            dg.AutomationConditionSensorDefinition("automation", target=dg.AssetSelection.all(),
                                                   default_status=dg.DefaultSensorStatus.RUNNING, minimum_interval_seconds=30),
            dataset_config_sensor(hydra),
            trial_log_sensor(resources["storage"]),
        ],
        schedules=schedules,
        executor=dg.multiprocess_executor.configured({"max_concurrent": 2, "start_method": {"forkserver": {}}}),
    )


@dg.definitions
def defs() -> dg.Definitions:
    return build_definitions()
