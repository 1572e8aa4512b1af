"""Results: the real-robot trial table and `results_db`, the DuckDB file with a view per results table."""


import json

import dagster as dg

from assets.lib import REFRESH, markdown_table
from dexbev.results import EMPTY_PARTITION, SCHEMAS, query, refresh_views, remove_rows, write_rows
from workflows.resources import ResultsDB, Storage

GROUP = "results"


@dg.asset(group_name=GROUP, code_version="1", kinds={"parquet"})
def real_robot_results(context: dg.AssetExecutionContext, storage: Storage) -> dg.MaterializeResult:
    """Real-robot trials from `<storage>/trials/*.jsonl` (one JSON object per trial, the columns of the
    `real_robot` table; the full log format comes with the real-robot issue)."""
    fields = SCHEMAS["real_robot"].names
    storage.trials.mkdir(parents=True, exist_ok=True)
    files = sorted(storage.trials.glob("*.jsonl"))
    total = 0
    for path in files:
        rows = []
        for n, line in enumerate(path.read_text().splitlines(), start=1):
            if not line.strip():
                continue
            try:
                trial = json.loads(line)
            except json.JSONDecodeError as err:
                raise ValueError(f"{path}: line {n} is not JSON: {err}") from err
            unknown = set(trial) - set(fields)
            if unknown:
                raise ValueError(f"{path}: line {n} has unknown fields {sorted(unknown)}; expected {fields}")
            rows.append({**{f: None for f in fields}, **trial, "log_file": path.name})
        write_rows(storage.results, "real_robot", path.stem, rows)
        total += len(rows)
    known = {p.stem for p in files}
    for stale in (storage.results / "real_robot").glob("*.parquet"):
        if stale.stem not in known and stale.stem != EMPTY_PARTITION:
            remove_rows(storage.results, "real_robot", stale.stem)
    return dg.MaterializeResult(metadata={"trials": total, "logs": len(files), "folder": dg.MetadataValue.path(str(storage.trials))})


def results_db_asset(upstream: list[dg.AssetKey]) -> dg.AssetsDefinition:
    @dg.asset(name="results_db", group_name=GROUP, code_version="1", kinds={"duckdb"}, deps=upstream, automation_condition=REFRESH)
    def results_db(context: dg.AssetExecutionContext, storage: Storage, results: ResultsDB) -> dg.MaterializeResult:
        """The DuckDB file: one view per results table over its per-partition Parquet files."""
        counts = refresh_views(storage.results, results.path)

        summary = []
        if counts.get("sim_evaluation"):
            cols, rows = query(results.path, SIM_SUMMARY)
            summary = [dict(zip(cols, r)) for r in rows]
        return dg.MaterializeResult(metadata={
            "tables": dg.MetadataValue.json(counts), "path": dg.MetadataValue.path(results.path),
            "sim_success": markdown_table(summary, ["experiment", "robot", "condition", "episodes", "success_rate"]),
        })

    return results_db


SIM_SUMMARY = """
SELECT experiment, robot, condition, count(*) AS episodes, avg(success::INT) AS success_rate
FROM sim_evaluation GROUP BY ALL ORDER BY experiment, robot, condition
"""
