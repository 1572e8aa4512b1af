"""Dagster software-defined assets of the DexBEV platform, one module per stage; each asset is a thin
wrapper that reads its config, calls the `dexbev` library, writes through the store and returns metadata.

dataset_config -> raw_episodes -> aligned_episodes -> bev_cache -> training_run -> sim_evaluation;
real_robot_results; results_db -> reports. `partitions` and `lib` hold what they share; `tabletop_demo` is the
table-top geometry demo.
"""

import warnings

import dagster as dg

# Partitioned asset checks are a Dagster "preview" feature this project uses knowingly; say so once,
# here, rather than in every process that loads the code location.
warnings.filterwarnings(
    "ignore", message="Specifying a partitions_def on an AssetCheckSpec", category=dg.PreviewWarning
)
