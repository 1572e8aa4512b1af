"""`results_db`: the DuckDB file, one view per results table over its per-partition Parquet files."""

import dagster as dg

from assets.lib import REFRESH, markdown_table
from assets.resources import ResultsDB, Storage
from dexbev.results import query, refresh_views

GROUP = "results"


def results_db_asset(upstream: list[dg.AssetKey]) -> dg.AssetsDefinition:
    @dg.asset(
        name="results_db",
        group_name=GROUP,
        code_version="1",
        kinds={"duckdb"},
        deps=upstream,
        automation_condition=REFRESH,
    )
    def results_db(context: dg.AssetExecutionContext, storage: Storage, results: ResultsDB) -> dg.MaterializeResult:
        """The DuckDB file: one view per results table over its per-partition Parquet files."""
        counts = refresh_views(storage.results, results.path)

        summary = []
        if counts.get("sim_evaluation"):
            cols, rows = query(results.path, SIM_SUMMARY)
            summary = [dict(zip(cols, r)) for r in rows]
        return dg.MaterializeResult(
            metadata={
                "tables": dg.MetadataValue.json(counts),
                "path": dg.MetadataValue.path(results.path),
                "sim_success": markdown_table(
                    summary, ["experiment", "robot", "condition", "episodes", "success_rate"]
                ),
            }
        )

    return results_db


SIM_SUMMARY = """
SELECT experiment, robot, condition, count(*) AS episodes, avg(success::INT) AS success_rate
FROM sim_evaluation GROUP BY ALL ORDER BY experiment, robot, condition
"""
