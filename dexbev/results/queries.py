"""Reading the results: SQL on the DuckDB file, and the tables the reports and the CLI print (the success grid,
the suite's summary, where failed episodes failed)."""

from __future__ import annotations

import math
from pathlib import Path

from dexbev.names import check_name
from dexbev.protocol import CONDITIONS, HEADLINE_CONDITIONS


def query(db_file: str | Path, sql: str):
    """Run ``sql`` read-only against the results file; returns a DuckDB relation's rows and column names."""
    import duckdb

    with duckdb.connect(str(db_file), read_only=True) as con:
        rel = con.sql(sql)
        return rel.columns, rel.fetchall()


def has_view(db_file: str | Path, name: str) -> bool:
    """Whether the results file has the view ``name`` (``refresh_views`` creates one per table with rows)."""
    _, rows = query(db_file, f"SELECT count(*) FROM duckdb_views() WHERE view_name = '{check_name(name, 'view')}'")
    return rows[0][0] > 0


def format_table(columns: list[str], rows: list[tuple]) -> str:
    """A markdown table of query results."""

    def cell(v):  # 3 significant digits, but never an exponent for a count of seconds or steps
        if not isinstance(v, float) or not math.isfinite(v):
            return str(v)
        if v.is_integer() and abs(v) < 1e15:
            return str(int(v))
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def success_grid(db_file: str | Path, like: str = "%", conditions=CONDITIONS) -> str:
    """The markdown table of ``sim_success``: one row per experiment x task x robot (experiments matching the SQL
    pattern ``like``), one column per condition, each cell "k/n = p% [lo, hi]" (Wilson 95%), "–" if not run."""
    cells = ", ".join(
        "max(CASE WHEN condition = ? THEN successes || '/' || episodes || ' = ' || round(success_pct)::INT || '% [' "
        "|| (wilson_lo_pct + 0.0) || ', ' || wilson_hi_pct || ']' END)"
        for _ in conditions
    )  # + 0.0: no "-0.0"
    import duckdb

    with duckdb.connect(str(db_file), read_only=True) as con:
        rows = con.execute(
            f"SELECT experiment, task, robot, {cells} FROM sim_success WHERE experiment LIKE ? "
            "GROUP BY ALL ORDER BY ALL",
            [*conditions, like],
        ).fetchall()
    header = "| experiment | task | robot | " + " | ".join(conditions) + " |"
    lines = [header, "|---|---|---|" + "---:|" * len(conditions)]
    lines += ["| " + " | ".join("–" if v is None else str(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def suite_summary(db_file: str | Path, like: str = "%", conditions=HEADLINE_CONDITIONS):
    """Tab. 2's shape: per experiment, each condition's success averaged over its tasks and robots (each cell
    weighted equally), with the number of cells averaged; "–" where a condition has none."""
    import duckdb

    cells = ", ".join(
        "max(CASE WHEN condition = ? THEN round(mean_pct, 1) || ' (' || cells || ')' END)" for _ in conditions
    )
    with duckdb.connect(str(db_file), read_only=True) as con:
        rows = con.execute(
            "WITH c AS (SELECT experiment, condition, avg(success_pct) AS mean_pct, count(*) AS cells "
            "FROM sim_success WHERE experiment LIKE ? GROUP BY ALL) "
            f"SELECT experiment, {cells} FROM c GROUP BY ALL ORDER BY ALL",
            [like, *conditions],
        ).fetchall()
    lines = ["| experiment | " + " | ".join(f"{c} % (cells)" for c in conditions) + " |"]
    lines.append("|---|" + "---:|" * len(conditions))
    lines += ["| " + " | ".join("–" if v is None else str(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


#: Columns of ``failure_modes``: where a failed episode failed, from its outcome columns (``OutcomeTracker``).
FAILURE_MODES = ("missed_reach", "wrong_object", "missed_grasp", "lifted_not_held", "placed_off_target", "no_outcome")


def failure_modes(
    db_file: str | Path, like: str = "%", reach_m: float = 0.03, lift_m: float = 0.01, target_m: float = 0.05
) -> tuple[list[str], list[tuple]]:
    """Per experiment x task x robot x condition: episodes, successes, and the failures split by where they
    failed: the TCP never came within ``reach_m`` of the object (``missed_reach``), but of the task's target
    (``wrong_object``: recorded since ``min_tcp_target_m``; earlier episodes count as missed reaches); it did, but
    the object never rose ``lift_m`` (``missed_grasp``); it rose and ended more than ``target_m`` from the task's
    target object (``placed_off_target``: dropped on the way or set down at the wrong place; tasks with a target
    only); it rose but the episode did not succeed otherwise (``lifted_not_held``: dropped, not high enough, or at
    the target but not released); episodes evaluated before the outcome columns existed (``no_outcome``)."""
    import duckdb

    with duckdb.connect(str(db_file), read_only=True) as con:
        columns = {r[0] for r in con.execute("DESCRIBE sim_evaluation").fetchall()}
        if not {"min_tcp_object_m", "max_object_lift_m"} <= columns:
            raise ValueError(
                f"{db_file}: sim_evaluation has no outcome columns (min_tcp_object_m, max_object_lift_m); "
                f"evaluate again with this version to record them"
            )
        task = "coalesce(task, '')" if "task" in columns else "''"
        target = "final_target_m" if "final_target_m" in columns else "NULL::DOUBLE"
        to_target = "coalesce(min_tcp_target_m <= $reach, false)" if "min_tcp_target_m" in columns else "false"
        lifted = "NOT success AND min_tcp_object_m <= $reach AND max_object_lift_m >= $lift"
        rel = con.execute(
            f"SELECT experiment, {task} AS task, robot, condition, count(*) AS episodes, "
            "sum(success::INT) AS successes, "
            f"count(*) FILTER (WHERE NOT success AND min_tcp_object_m > $reach AND NOT {to_target}) AS missed_reach, "
            f"count(*) FILTER (WHERE NOT success AND min_tcp_object_m > $reach AND {to_target}) AS wrong_object, "
            "count(*) FILTER (WHERE NOT success AND min_tcp_object_m <= $reach AND max_object_lift_m < $lift) "
            "AS missed_grasp, "
            f"count(*) FILTER (WHERE {lifted} AND coalesce({target} <= $target, true)) AS lifted_not_held, "
            f"count(*) FILTER (WHERE {lifted} AND {target} > $target) AS placed_off_target, "
            "count(*) FILTER (WHERE NOT success AND (min_tcp_object_m IS NULL OR max_object_lift_m IS NULL)) "
            "AS no_outcome "
            "FROM sim_evaluation WHERE experiment LIKE $like GROUP BY ALL ORDER BY ALL",
            {"reach": reach_m, "lift": lift_m, "target": target_m, "like": like},
        )
        return [d[0] for d in rel.description], rel.fetchall()
