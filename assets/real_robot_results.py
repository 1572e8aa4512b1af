"""`real_robot_results`: the real-robot trial table (Tab. 3), from the trial-log folder."""

import dagster as dg

from assets.lib import markdown_table
from assets.resources import Storage
from dexbev.results import EMPTY_PARTITION, partition_files, remove_rows, write_rows

GROUP = "results"
ROWS_CHECK = "trial_rows_valid"
#: The metadata key of the trial folder's state the table was read from (`dexbev.results.trials.folder_state`).
LOGS_STATE = "logs_state"


@dg.asset(
    group_name=GROUP,
    code_version="2",
    kinds={"parquet"},
    check_specs=[
        dg.AssetCheckSpec(ROWS_CHECK, asset="real_robot_results", description="every row of every trial log reads")
    ],
)
def real_robot_results(context: dg.AssetExecutionContext, storage: Storage) -> dg.MaterializeResult:
    """Real-robot trials from `<storage>/trials/*.jsonl|*.csv` (the format: `dexbev/results/trials.py`,
    docs/results/real-robot-trials.md). A bad row is reported with its file and line and left out; good rows are kept.
    Rows with `source: published` are figures copied from a paper, not trials run here."""
    from dexbev.results.trials import folder_state, log_files, read_trial_logs

    storage.trials.mkdir(parents=True, exist_ok=True)
    state = folder_state(storage.trials)  # before reading: an edit during the run makes the sensor ask again
    files = log_files(storage.trials)
    rows, problems = [], []
    for log in read_trial_logs(files):
        write_rows(storage.results, "real_robot", log.path.name, log.rows)
        rows += log.rows
        problems += log.problems
    for message in problems:
        context.log.warning(message)
    known = {p.name for p in files}
    for stale in partition_files(storage.results / "real_robot"):
        if stale.stem not in known and stale.stem != EMPTY_PARTITION:
            remove_rows(storage.results, "real_robot", stale.stem)
    published = [r for r in rows if r["source"] == "published"]
    return dg.MaterializeResult(
        metadata={
            "rows": len(rows),
            "trials": sum(r["trials"] for r in rows),
            "trials_ours": sum(r["trials"] for r in rows if r["source"] == "ours"),
            "trials_published": dg.MetadataValue.int(sum(r["trials"] for r in published)),
            "published_note": "Rows with source 'published' are a paper's figures, copied, not trials run here: "
            + (", ".join(sorted({r["reference"] for r in published})) or "none"),
            "logs": len(files),
            "bad_rows": len(problems),
            "problems": dg.MetadataValue.md("\n".join(f"- `{m}`" for m in problems) or "none"),
            "folder": dg.MetadataValue.path(str(storage.trials)),
            LOGS_STATE: state,
            "per_log": markdown_table(
                [{"log": p.name, "rows": sum(r["log_file"] == p.name for r in rows)} for p in files], ["log", "rows"]
            ),
        },
        check_results=[
            dg.AssetCheckResult(
                check_name=ROWS_CHECK,
                passed=not problems,
                severity=dg.AssetCheckSeverity.WARN,
                metadata={"bad_rows": len(problems), "first": problems[0] if problems else ""},
            )
        ],
    )
