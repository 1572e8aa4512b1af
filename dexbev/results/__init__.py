"""The results database: per-partition Parquet files under one folder (``store``), DuckDB views over them
(``views``), the tables read from them (``queries``) and targets checked on them (``targets``).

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

from dexbev.results.queries import (
    FAILURE_MODES,
    failure_modes,
    format_table,
    has_view,
    query,
    success_grid,
    suite_summary,
)
from dexbev.results.store import EMPTY_PARTITION, SCHEMAS, partition_files, remove_rows, write_rows
from dexbev.results.targets import check_targets
from dexbev.results.views import refresh_views, wilson_interval, wilson_sql

__all__ = [
    "EMPTY_PARTITION",
    "FAILURE_MODES",
    "SCHEMAS",
    "check_targets",
    "failure_modes",
    "format_table",
    "has_view",
    "partition_files",
    "query",
    "refresh_views",
    "remove_rows",
    "success_grid",
    "suite_summary",
    "wilson_interval",
    "wilson_sql",
    "write_rows",
]
