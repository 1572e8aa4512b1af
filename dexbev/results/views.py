"""The DuckDB views over the results' Parquet files: one per table, ``sim_success`` (success with its Wilson 95%
interval per cell) and ``real_robot_summary`` (Tab. 3's cells); and the Wilson interval they compute."""

from __future__ import annotations

import math
from pathlib import Path

from dexbev.names import check_name
from dexbev.results.store import EMPTY_PARTITION, SCHEMAS, partition_files, write_rows


def refresh_views(results: str | Path, db_file: str | Path | None = None) -> dict[str, int]:
    """(Re)create one view per table folder in the DuckDB file; returns the row count of each view."""
    import duckdb

    results = Path(results).resolve()
    db_file = Path(db_file) if db_file else results / "results.duckdb"
    tables = (
        sorted({p.name for p in results.iterdir() if p.is_dir()} | set(SCHEMAS))
        if results.exists()
        else sorted(SCHEMAS)
    )
    counts = {}
    db_file.parent.mkdir(parents=True, exist_ok=True)
    with duckdb.connect(str(db_file)) as con:
        for table in tables:
            check_name(table, "results table")
            files = sorted(partition_files(results / table))
            if not files:
                if table not in SCHEMAS:
                    continue
                write_rows(results, table, EMPTY_PARTITION, [])
            # `[!.]`: not a writer's hidden temporary file (io.atomic_path), which may be half-written
            glob = str(results / table / "[!.]*.parquet").replace("'", "''")
            con.execute(f"CREATE OR REPLACE VIEW {table} AS SELECT * FROM read_parquet('{glob}', union_by_name = true)")
            counts[table] = con.execute(f"SELECT count(*) FROM {table}").fetchall()[0][0]
        columns = (
            {r[0] for r in con.execute("DESCRIBE sim_evaluation").fetchall()} if "sim_evaluation" in counts else set()
        )
        if {"experiment", "robot", "condition", "success"} <= columns:
            con.execute(SIM_SUCCESS_VIEW.format(task="coalesce(task, '')" if "task" in columns else "''"))
            counts["sim_success"] = con.execute("SELECT count(*) FROM sim_success").fetchall()[0][0]
        con.execute(REAL_ROBOT_SUMMARY_VIEW)
        counts["real_robot_summary"] = con.execute("SELECT count(*) FROM real_robot_summary").fetchall()[0][0]
    return counts


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of ``successes`` / ``n``, in percent (the views' ``wilson_*_pct``, in Python)."""
    p = successes / n
    centre, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo, hi = 100 * (centre - half) / (1 + z * z / n), 100 * (centre + half) / (1 + z * z / n)
    return max(0.0, lo), min(100.0, hi)  # at 0 or n successes rounding falls a hair outside (-0.0 in a table)


def wilson_sql(successes: str, n: str, bound: str) -> str:
    """SQL for the Wilson score 95% interval's ``lo`` or ``hi`` bound (z = 1.96), in percent."""
    sign = {"lo": "-", "hi": "+"}[bound]
    p = f"({successes} / {n})"
    return (
        f"greatest(0.0, least(100.0, round(100 * (({p} + 1.96^2 / (2 * {n})) {sign} 1.96 * sqrt({p} * (1 - {p}) / {n}"
        f" + 1.96^2 / (4 * {n}^2))) / (1 + 1.96^2 / {n}), 1)))"
    )


#: Success per experiment x task x robot x condition with its Wilson score 95% interval, in percent
#: (``{task}``: the column, or an empty one for rows written before tasks were recorded).
SIM_SUCCESS_VIEW = f"""
CREATE OR REPLACE VIEW sim_success AS
WITH cells AS (
    SELECT experiment, {{task}} AS task, robot, condition, count(*) AS episodes, sum(success::INT) AS successes
    FROM sim_evaluation GROUP BY ALL
)
SELECT experiment, task, robot, condition, episodes, successes, round(100 * successes / episodes, 1) AS success_pct,
       {wilson_sql("successes", "episodes", "lo")} AS wilson_lo_pct,
       {wilson_sql("successes", "episodes", "hi")} AS wilson_hi_pct
FROM cells ORDER BY experiment, task, robot, condition
"""

#: Real-robot success per task x platform x method (and source: ours or published), Tab. 3's cells.
REAL_ROBOT_SUMMARY_VIEW = f"""
CREATE OR REPLACE VIEW real_robot_summary AS
WITH cells AS (
    SELECT task, platform, method, source, any_value(reference) AS reference,
           sum(trials)::INT AS trials, sum(successes)::INT AS successes
    FROM real_robot GROUP BY task, platform, method, source
)
SELECT task, platform, method, source, trials, successes, round(100 * successes / trials, 1) AS success_pct,
       {wilson_sql("successes", "trials", "lo")} AS wilson_lo_pct,
       {wilson_sql("successes", "trials", "hi")} AS wilson_hi_pct, reference
FROM cells ORDER BY task, platform, source, method
"""
