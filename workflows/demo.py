"""`make demo`, the main job: the whole graph for the demo experiment, on a real Dagster instance.

    python -m workflows.demo [--storage outputs/store] [--steps N] [--episodes N]

With embedded defaults (a project-local `DAGSTER_HOME` with SQLite, `results.duckdb` under the
storage root, offline wandb) it registers the datasets of `conf/experiment/demo.yaml` as
partitions, materialises dataset_config -> raw_episodes -> aligned_episodes -> bev_cache (with
their checks) for each, trains the demo policy, evaluates it under every benchmark condition,
builds real_robot_results and results_db, prints the results from DuckDB and ends with the
commands to open the UI and query the file.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Dagster's console logger at WARNING: the stages' own progress bars say what is happening.
QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}


def _environment(storage: Path) -> None:
    os.environ.setdefault("DAGSTER_HOME", str(ROOT / ".dagster_home"))
    home = Path(os.environ["DAGSTER_HOME"])
    home.mkdir(parents=True, exist_ok=True)
    if not (home / "dagster.yaml").exists():  # SQLite, no telemetry, run monitoring (deploy/dagster.yaml)
        shutil.copyfile(ROOT / "deploy" / "dagster.yaml", home / "dagster.yaml")
    os.environ.setdefault("WANDB_MODE", "offline")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ["DEXBEV_STORAGE"] = str(storage)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--storage", type=Path, default=ROOT / "outputs" / "store")
    parser.add_argument("--experiment", default="demo")
    args = parser.parse_args(argv)
    _environment(args.storage.resolve())

    import dagster as dg

    from assets.partitions import condition_partitions, dataset_partitions
    from assets.sim_evaluation import evaluation_key
    from assets.training_run import training_key
    from dexbev.results import format_table, query
    from workflows.definitions import build_definitions

    defs = build_definitions()
    hydra = defs.resources["hydra"]
    exp = hydra.experiment(args.experiment)
    instance = dg.DagsterInstance.get()
    job = defs.resolve_implicit_global_asset_job_def()
    start = time.perf_counter()

    def run(keys, partition=None):
        selection = [dg.AssetKey.from_user_string(k) if isinstance(k, str) else k for k in keys]
        result = job.execute_in_process(
            instance=instance, partition_key=partition, asset_selection=selection, raise_on_error=True, run_config=QUIET
        )
        step = f"{', '.join(k.to_user_string() for k in selection)}" + (f" [{partition}]" if partition else "")
        print(f"[{time.perf_counter() - start:6.0f} s] materialised {step}", flush=True)
        return result

    new = [d for d in exp.datasets if not instance.has_dynamic_partition(dataset_partitions.name, d)]
    if new:
        instance.add_dynamic_partitions(dataset_partitions.name, new)
    for name in exp.datasets:
        run(["dataset_config", "raw_episodes", "aligned_episodes", "bev_cache"], name)
    run([training_key(exp.name)])
    for condition in condition_partitions.get_partition_keys():
        run([evaluation_key(exp.name)], condition)
    run(["real_robot_results", "results_db"])

    db = defs.resources["results"].path
    print(f"\nResults ({db}), after {time.perf_counter() - start:.0f} s:\n")
    cols, rows = query(db, "SELECT dataset, robot, episodes, samples FROM datasets ORDER BY dataset")
    print(format_table(cols, rows) + "\n")
    cols, rows = query(
        db,
        "SELECT experiment, steps, round(first_loss, 3) AS first_loss, round(final_loss, 3) AS final_loss, "
        "round(seconds) AS seconds FROM training",
    )
    print(format_table(cols, rows) + "\n")
    cols, rows = query(
        db,
        "SELECT experiment, robot, condition, count(*) AS episodes, avg(success::INT) AS success_rate "
        "FROM sim_evaluation GROUP BY ALL ORDER BY robot, condition",
    )
    print(format_table(cols, rows))
    home = os.environ["DAGSTER_HOME"]
    env = f"DAGSTER_HOME={home} DEXBEV_STORAGE={args.storage.resolve()}"
    dagster, python = ROOT / ".venv/bin/dagster", ROOT / ".venv/bin/python"
    query_cmd = f"import duckdb; print(duckdb.connect('{db}', read_only=True).sql('FROM sim_evaluation'))"
    print(f"""
Open the UI (the whole graph, with these materialisations):
  {env} {dagster} dev -h 127.0.0.1 -p 3000
Materialise one dataset's cache from the command line:
  {env} {dagster} asset materialize -m workflows.definitions --select bev_cache --partition {exp.datasets[0]}
Query the results:
  {python} -c "{query_cmd}"
""")
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    sys.exit(run_cli(main))
