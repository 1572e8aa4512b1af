"""`real_robot_results`: the real-robot trial table, from the trial-log folder."""

import json

import dagster as dg

from assets.resources import Storage
from dexbev.results import EMPTY_PARTITION, SCHEMAS, remove_rows, write_rows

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
            rows.append({**dict.fromkeys(fields), **trial, "log_file": path.name})
        write_rows(storage.results, "real_robot", path.stem, rows)
        total += len(rows)
    known = {p.stem for p in files}
    for stale in (storage.results / "real_robot").glob("*.parquet"):
        if stale.stem not in known and stale.stem != EMPTY_PARTITION:
            remove_rows(storage.results, "real_robot", stale.stem)
    return dg.MaterializeResult(
        metadata={"trials": total, "logs": len(files), "folder": dg.MetadataValue.path(str(storage.trials))}
    )
