"""The results database: per-partition Parquet files under one folder, and DuckDB views over them.

    <results>/<table>/<partition>.parquet     written by the stage that owns the partition
    <results>/results.duckdb                   views: one per table, over <results>/<table>/*.parquet,
                                               and sim_success (success % with Wilson 95% intervals)

Parallel partitions each write their own file (atomically), so they never contend for DuckDB's
single writer; only ``refresh_views`` opens the database for writing. Query it from anywhere:

    duckdb outputs/store/results/results.duckdb "SELECT * FROM sim_evaluation"
    python -c "import duckdb; print(duckdb.connect('outputs/store/results/results.duckdb', read_only=True) \\
        .sql('FROM datasets'))"
    python -m dexbev.results outputs/result/results/results.duckdb [--like 'result_%']    # the success grid, markdown
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from dexbev.io import atomic_path
from dexbev.names import check_name
from dexbev.results.trials import TRIAL_SCHEMA

#: The file that keeps an empty fixed-schema table's view valid.
EMPTY_PARTITION = "schema-only"
#: Tables with a fixed schema, so their views exist (empty) before any row is written.
SCHEMAS: dict[str, pa.Schema] = {"real_robot": TRIAL_SCHEMA}


def write_rows(results: str | Path, table: str, partition: str, rows: list[dict] | pa.Table) -> Path:
    """Replace ``<results>/<table>/<partition>.parquet`` with ``rows`` (a list of dicts or a table)."""
    check_name(table, "results table", str(results))
    check_name(partition, "results partition", str(Path(results) / table))
    if not isinstance(rows, pa.Table) and table not in SCHEMAS:  # every row's keys: from_pylist reads the first's
        keys = list(dict.fromkeys(k for row in rows for k in row))
        rows = [{k: row.get(k) for k in keys} for row in rows]
    data = rows if isinstance(rows, pa.Table) else pa.Table.from_pylist(rows, schema=SCHEMAS.get(table))
    path = Path(results) / table / f"{partition}.parquet"
    with atomic_path(path) as tmp:
        pq.write_table(data, tmp)
    return path


def remove_rows(results: str | Path, table: str, partition: str) -> None:
    (Path(results) / table / f"{partition}.parquet").unlink(missing_ok=True)


def partition_files(folder: str | Path) -> list[Path]:
    """A table's partition files: its ``*.parquet``, not the hidden temporary files of writers in progress."""
    folder = Path(folder)
    return [p for p in folder.glob("*.parquet") if not p.name.startswith(".")] if folder.exists() else []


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
    return 100 * (centre - half) / (1 + z * z / n), 100 * (centre + half) / (1 + z * z / n)


def wilson_sql(successes: str, n: str, bound: str) -> str:
    """SQL for the Wilson score 95% interval's ``lo`` or ``hi`` bound (z = 1.96), in percent."""
    sign = {"lo": "-", "hi": "+"}[bound]
    p = f"({successes} / {n})"
    return (
        f"round(100 * (({p} + 1.96^2 / (2 * {n})) {sign} 1.96 * sqrt({p} * (1 - {p}) / {n} + 1.96^2 / (4 * {n}^2)))"
        f" / (1 + 1.96^2 / {n}), 1)"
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


def success_grid(
    db_file: str | Path,
    like: str = "%",
    conditions=("official", "camera", "layout", "camera+layout", "mount", "camera+layout+mount"),
) -> str:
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


def suite_summary(
    db_file: str | Path, like: str = "%", conditions=("official", "camera+layout", "camera+layout+mount")
):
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


def check_targets(db_file: str | Path, spec: dict) -> list[dict]:
    """Each target of ``spec`` (``conf/targets/*.yaml``) checked against ``sim_success``: one dict per target with
    ``status`` (met / missed / pending), the cells that met it, and the worst cell's values.

    ``spec``: ``episodes`` (a complete cell's count), ``cells`` (task -> robots) and ``targets``, each with a
    ``name``, a ``model`` experiment and a ``condition``, and either ``rivals`` with ``lead_points`` (in every cell,
    the model's success minus the best rival's is at least that) or ``mean_pct`` (the model's success averaged over
    the cells is at least that). A cell whose episodes are not all in is pending: a lead target is missed as soon as
    the model's complete cell is short of the lead over one rival whose cell is complete (the best rival can only be
    better), and met once every rival's cell is in; a mean target is checked once every cell is in.
    """
    import duckdb

    with duckdb.connect(str(db_file), read_only=True) as con:
        got = {
            (e, t, r, c): (n, pct)
            for e, t, r, c, n, pct in con.execute(
                "SELECT experiment, task, robot, condition, episodes, success_pct FROM sim_success"
            ).fetchall()
        }
    episodes = int(spec["episodes"])
    cells = [(str(t), str(r)) for t, robots in spec["cells"].items() for r in robots]

    def complete(exp, task, robot, condition):  # success % of a complete cell, else None
        n, pct = got.get((exp, task, robot, condition), (0, None))
        return pct if n >= episodes else None

    out = []
    for target in spec["targets"]:
        model, condition = str(target["model"]), str(target["condition"])
        cell = functools.partial(complete, condition=condition)
        row = {"target": str(target["name"]), "model": model, "condition": condition}
        if ("mean_pct" in target) == ("rivals" in target and "lead_points" in target):
            raise ValueError(f"target {target['name']!r}: give either mean_pct, or rivals and lead_points")
        if "mean_pct" in target:
            values = [cell(model, t, r) for t, r in cells]
            done = [v for v in values if v is not None]
            mean = sum(done) / len(done) if done else None
            row.update(required=f"mean >= {target['mean_pct']}%", cells=f"{len(done)}/{len(cells)} in")
            row["value"] = "–" if mean is None else f"mean {mean:.1f}%" + ("" if len(done) == len(cells) else " so far")
            row["status"] = (
                "pending" if len(done) < len(cells) else "met" if mean >= float(target["mean_pct"]) else "missed"
            )
        else:
            rivals, need = [str(x) for x in target["rivals"]], float(target["lead_points"])
            leads, met, missed = [], 0, 0
            for t, r in cells:
                mine = cell(model, t, r)
                theirs = [(v, x) for v, x in ((cell(x, t, r), x) for x in rivals) if v is not None]
                if mine is None or not theirs:
                    continue
                best, who = max(theirs)
                leads.append((mine - best, f"{t}/{r}: {mine:.0f}% vs {who} {best:.0f}%"))
                # Behind one rival already is behind the best; ahead of all needs all of them in.
                missed += mine - best < need
                met += mine - best >= need and len(theirs) == len(rivals)
            worst = min(leads) if leads else None
            row.update(required=f"lead >= {need:g} points in every cell", cells=f"{met}/{len(cells)} met")
            row["value"] = "–" if worst is None else f"worst {worst[1]} ({worst[0]:+.0f})"
            row["status"] = "missed" if missed else "met" if met == len(cells) else "pending"
        out.append(row)
    return out


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m dexbev.results",
        description="Print the success grid (experiment x task x robot x condition) of a results file.",
    )
    parser.add_argument("db_file", type=Path)
    parser.add_argument("--like", default="%", help="SQL LIKE pattern on the experiment name, e.g. 'result_%%'")
    parser.add_argument(
        "--failures",
        action="store_true",
        help="also print where the failed episodes failed (missed reach, wrong object, missed grasp, not held, ...)",
    )
    parser.add_argument("--conditions", default=None, help="comma-separated condition columns (default: all six)")
    parser.add_argument("--summary", action="store_true", help="first the mean over tasks and robots (Tab. 2's shape)")
    parser.add_argument(
        "--targets", type=Path, default=None, help="also check the targets of a file such as conf/targets/suite.yaml"
    )
    args = parser.parse_args(argv)
    if not args.db_file.is_file():
        parser.error(f"{args.db_file}: no such results file (materialise results_db, or run an evaluation first)")
    if args.summary:
        print(suite_summary(args.db_file, args.like))
        print()
    conditions = args.conditions.split(",") if args.conditions else None
    print(success_grid(args.db_file, args.like, *([conditions] if conditions else [])))
    if args.failures:
        print()
        print(format_table(*failure_modes(args.db_file, args.like)))
    if args.targets:
        from omegaconf import OmegaConf

        if not args.targets.is_file():
            parser.error(f"{args.targets}: no such targets file (conf/targets/ holds them)")

        checked = check_targets(args.db_file, OmegaConf.to_container(OmegaConf.load(args.targets), resolve=True))
        columns = ["target", "model", "condition", "required", "cells", "value", "status"]
        print()
        print(format_table(columns, [tuple(row[c] for c in columns) for row in checked]))
    return 0
