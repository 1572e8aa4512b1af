"""`make demo`, the main job: the whole graph for the demo experiment, on a real Dagster instance.

    python -m workflows.demo [--storage outputs/store] [--steps N] [--episodes N]

With embedded defaults (a project-local `DAGSTER_HOME` with SQLite, `results.duckdb` under the
storage root, offline wandb) it registers the datasets of `conf/experiment/demo.yaml` as
partitions, materialises dataset_config -> raw_episodes -> aligned_episodes -> bev_cache (with
their checks) for each, trains the demo policy, evaluates it under every benchmark condition,
restores and evaluates the committed vision checkpoint (`demo_dexbev`: official and camera+layout), builds
real_robot_results (with the paper's published Tab. 3 as the example trial log), results_db and reports,
prints the results from DuckDB, every failed asset check and the report files, and ends with the commands to
open the UI and query the file.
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


#: The committed vision checkpoint the demo evaluates (conf/experiment/demo_dexbev.yaml), and its conditions.
VISION = "demo_dexbev"
VISION_CONDITIONS = ("official", "camera+layout")
EXAMPLE_TRIALS = ROOT / "docs" / "examples" / "trials" / "published_dexbev_paper_tab3.jsonl"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--storage", type=Path, default=ROOT / "outputs" / "store")
    parser.add_argument("--experiment", default="demo")
    parser.add_argument("--no-vision", action="store_true", help=f"skip the committed vision policy ({VISION})")
    args = parser.parse_args(argv)
    _environment(args.storage.resolve())

    import dagster as dg

    from assets.partitions import dataset_partitions
    from workflows.definitions import build_definitions

    defs = build_definitions()
    exp = defs.resources["hydra"].experiment(args.experiment)
    instance = dg.DagsterInstance.get()
    job = defs.resolve_implicit_global_asset_job_def()
    start = time.perf_counter()
    failed_checks: list[str] = []

    def run(keys, partition=None):
        selection = [dg.AssetKey.from_user_string(k) if isinstance(k, str) else k for k in keys]
        result = job.execute_in_process(
            instance=instance, partition_key=partition, asset_selection=selection, raise_on_error=True, run_config=QUIET
        )
        failed_checks.extend(_failed_checks(result, partition))
        step = f"{', '.join(k.to_user_string() for k in selection)}" + (f" [{partition}]" if partition else "")
        print(f"[{time.perf_counter() - start:6.0f} s] materialised {step}", flush=True)
        return result

    new = [d for d in exp.datasets if not instance.has_dynamic_partition(dataset_partitions.name, d)]
    if new:
        instance.add_dynamic_partitions(dataset_partitions.name, new)
    trials = Path(defs.resources["storage"].trials)
    trials.mkdir(parents=True, exist_ok=True)
    if not (trials / EXAMPLE_TRIALS.name).exists():  # the paper's published Tab. 3, so Tab. 3 has rows
        shutil.copyfile(EXAMPLE_TRIALS, trials / EXAMPLE_TRIALS.name)
    for keys, partition in demo_plan(exp, vision=not args.no_vision):
        report = run(keys, partition)
    _print_results(defs, exp, report, failed_checks, time.perf_counter() - start, args.storage.resolve())
    return 0


def demo_plan(exp, vision: bool = True) -> list[tuple[list[str], str | None]]:
    """What `make demo` materialises, in order, as (asset keys, partition): each dataset's chain, the demo policy's
    training and its evaluations, the committed vision checkpoint's restore and its two evaluations, then the
    results. `tests/workflows/test_automation.py` checks that a UI started after it has nothing to do."""
    from assets.partitions import condition_partitions
    from assets.sim_evaluation import evaluation_key
    from assets.training_run import training_key

    plan = [(["dataset_config", "raw_episodes", "aligned_episodes", "bev_cache"], name) for name in exp.datasets]
    plan.append(([training_key(exp.name).to_user_string()], None))
    plan += [([evaluation_key(exp.name).to_user_string()], c) for c in condition_partitions.get_partition_keys()]
    if vision:  # the committed vision checkpoint: restored (no training), then evaluated
        plan.append(([training_key(VISION).to_user_string()], None))
        plan += [([evaluation_key(VISION).to_user_string()], c) for c in VISION_CONDITIONS]
    plan.append((["real_robot_results", "results_db", "reports"], None))
    return plan


def _failed_checks(result, partition) -> list[str]:
    out = []
    for event in result.all_events:
        if event.event_type_value != "ASSET_CHECK_EVALUATION":
            continue
        check = event.asset_check_evaluation_data
        if not check.passed:
            where = check.asset_key.to_user_string() + (f"[{partition}]" if partition else "")
            detail = {  # the numbers; tables and long texts stay in the UI
                k: round(v.value, 4) if isinstance(v.value, float) else v.value
                for k, v in check.metadata.items()
                if isinstance(v.value, (int, float)) or (isinstance(v.value, str) and len(v.value) < 80)
            }
            out.append(f"{where} {check.check_name} ({check.severity.value}): {detail}")
    return out


def _print_results(defs, exp, report, failed_checks, seconds, storage) -> None:
    from dexbev.results import format_table, query

    db = defs.resources["results"].path
    print(f"\nResults ({db}), after {seconds:.0f} s:\n")
    cols, rows = query(db, "SELECT dataset, robot, episodes, samples FROM datasets ORDER BY dataset")
    print(format_table(cols, rows) + "\n")
    cols, rows = query(
        db,
        "SELECT experiment, steps, round(first_loss, 3) AS first_loss, round(final_loss, 3) AS final_loss, "
        "round(seconds) AS seconds FROM training ORDER BY experiment",
    )
    print(format_table(cols, rows) + "\n")
    cols, rows = query(
        db,
        "SELECT experiment, robot, condition, successes || '/' || episodes AS success, success_pct, "
        "'[' || wilson_lo_pct || ', ' || wilson_hi_pct || ']' AS wilson_95 FROM sim_success "
        "ORDER BY experiment, robot, condition",
    )
    print(format_table(cols, rows))
    print(
        f"\nWhat the rows mean: `{exp.name}` is the privileged-state policy. It reads the object's pose, not a "
        "camera,\nso its `camera` and `mount` rows equal `official` by construction (a moved camera changes nothing "
        "it sees);\nonly `layout` tests it. "
        f"`{VISION}` is the committed vision policy (checkpoints/result_dexbev/: Dex-BEV, the BEV of both\n"
        "cameras with the robot drawn in and the wrist camera's tokens), restored, not retrained (its training row "
        "is the committed run's),\non seeds 1000-1009 of the 50 in docs/results.md: its camera+layout rows are "
        "what the method is for."
    )
    print("\nFailed checks:" if failed_checks else "\nEvery asset check passed.")
    for line in failed_checks:
        print(f"  - {line}")
    files = report.asset_materializations_for_node("reports")[0].metadata["files"].value
    print("\nReports (Tab. 1/2/3 and plots; the `reports` asset shows them in the UI):")
    for path in files.values():
        print(f"  {path}")
    home = os.environ["DAGSTER_HOME"]
    env = f"DAGSTER_HOME={home} DEXBEV_STORAGE={storage}"
    dagster, python = ROOT / ".venv/bin/dagster", ROOT / ".venv/bin/python"
    query_cmd = f"import duckdb; print(duckdb.connect('{db}', read_only=True).sql('FROM sim_success'))"
    print(f"""
Open the UI (the whole graph, with these materialisations; Ctrl-C or `kill <pid>` stops the UI and its daemon):
  {env} {python} -m workflows.dev -p 3000        # = make ui
Materialise one dataset's cache from the command line:
  {env} {dagster} asset materialize -m workflows.definitions --select bev_cache --partition {exp.datasets[0]}
Query the results:
  {python} -c "{query_cmd}"
""")


if __name__ == "__main__":
    from dexbev.cli import run_cli

    sys.exit(run_cli(main))
