"""The results' storage: one Parquet file per table and partition, written atomically by the stage that owns the
partition (``<results>/<table>/<partition>.parquet``)."""

from __future__ import annotations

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
