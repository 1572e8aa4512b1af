"""Real-robot trial logs (Tab. 3): the format, its parser, and the table they become.

A log is a ``.jsonl`` file (one JSON object per line) or a ``.csv`` file (a header row naming the fields), in
``<storage>/trials/``. Each row is one trial, or, for figures published as counts, one aggregate of several
(``trials`` + ``successes``). The fields (docs/results/real-robot-trials.md):

    task        str   required   e.g. fold_cloth
    platform    str   required   the robot as deployed, e.g. agilex, w1
    embodiment  str              the arm/hand configuration, e.g. dual_arm_gripper (default: the platform)
    method      str   required   e.g. dexbev, pi0
    checkpoint  str              the checkpoint's id (its path or hash); required for our own trials
    trial       int   >= 1       the trial's index; required unless the row is an aggregate
    success     bool             true/false (CSV also 1/0, yes/no); or leave it out and give progress
    progress    float 0..1       partial progress (stages done / stages); success defaults to progress == 1
    operator    str              who ran it
    timestamp   str              ISO 8601, e.g. 2026-12-21T14:03:00+00:00
    ood         str              the out-of-distribution tag: in_distribution (default), new_object, moved_camera...
    notes       str
    source      str              ours (default) or published: figures copied from a paper, not measured here
    reference   str              where published figures come from; required when source is published
    trials      int   >= 1       aggregate rows only: how many trials the row counts
    successes   int   0..trials  aggregate rows only

A bad row is reported with its file and line and left out; the file's good rows are kept. A trial is counted
once: a row repeating an earlier row's trial key (``TRIAL_KEY``: the same trial index of the same task, platform,
embodiment, method, checkpoint, OOD tag and source, in any log of the folder) is a bad row naming both lines.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa

#: Columns of the ``real_robot`` results table, one row per log row (``trials`` is 1 for a single trial).
TRIAL_SCHEMA = pa.schema(
    [
        ("task", pa.string()),
        ("platform", pa.string()),
        ("embodiment", pa.string()),
        ("method", pa.string()),
        ("checkpoint", pa.string()),
        ("trial", pa.int32()),
        ("trials", pa.int32()),
        ("successes", pa.int32()),
        ("success", pa.bool_()),
        ("progress", pa.float64()),
        ("operator", pa.string()),
        ("timestamp", pa.timestamp("us", tz="UTC")),
        ("ood", pa.string()),
        ("notes", pa.string()),
        ("source", pa.string()),
        ("reference", pa.string()),
        ("log_file", pa.string()),
        ("line", pa.int32()),
    ]
)
LOG_FIELDS = [f for f in TRIAL_SCHEMA.names if f not in ("log_file", "line")]
REQUIRED = ("task", "platform", "method")
SOURCES = ("ours", "published")
LOG_SUFFIXES = (".jsonl", ".csv")
#: What identifies one trial: a second row with the same values would count the same trial twice.
TRIAL_KEY = ("task", "platform", "embodiment", "method", "checkpoint", "ood", "source", "trial")


class BadTrialRow(ValueError):
    """One row that cannot be read; the message names the file and line."""


@dataclass
class TrialLog:
    """What a log file gave: its good rows and one message per bad row."""

    path: Path
    rows: list[dict] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def log_files(folder: str | Path) -> list[Path]:
    folder = Path(folder)
    if not folder.exists():
        return []
    return sorted(p for p in folder.iterdir() if p.suffix in LOG_SUFFIXES and not p.name.startswith("."))


def folder_state(folder: str | Path) -> str:
    """A short hash of the logs in ``folder`` (names, sizes and modification times): the trial sensor and the asset
    that read them agree on whether the table is up to date."""
    import hashlib

    state = {p.name: [p.stat().st_mtime_ns, p.stat().st_size] for p in log_files(folder)}
    return hashlib.sha256(json.dumps(state, sort_keys=True).encode()).hexdigest()[:16]


def read_trial_log(path: str | Path) -> TrialLog:
    """Parse one log; rows that fail go to ``problems`` as ``<file>:<line>: <what is wrong>``."""
    path = Path(path)
    log = TrialLog(path)
    try:
        raw_rows = list(_raw_rows(path))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        log.problems.append(f"{path}: cannot be read: {err}")
        return log
    for line, raw in raw_rows:
        try:
            if isinstance(raw, str):  # a JSONL line that did not parse
                raise BadTrialRow(raw)
            log.rows.append({**normalise_trial(raw), "log_file": path.name, "line": line})
        except BadTrialRow as err:
            log.problems.append(f"{path}:{line}: {err}")
    return log


def read_trial_logs(paths) -> list[TrialLog]:
    """Parse every log (in the order given) and keep each trial once: a row whose ``TRIAL_KEY`` an earlier row
    (in this log or an earlier one) already has goes to ``problems``, naming both lines, and out of ``rows``."""
    logs = [read_trial_log(p) for p in paths]
    first: dict[tuple, str] = {}
    for log in logs:
        kept = []
        for row in log.rows:
            if row["trial"] is None:  # an aggregate row counts trials that have no index
                kept.append(row)
                continue
            key = tuple(row[k] for k in TRIAL_KEY)
            here = f"{log.path}:{row['line']}"
            if key in first:
                what = " x ".join(f"{k} {row[k]!r}" for k in ("task", "platform", "method", "checkpoint"))
                log.problems.append(
                    f"{here}: trial {row['trial']} of {what} repeats {first[key]}; a trial is counted once, so this "
                    "row is left out (give it another `trial` index if it is another trial)"
                )
                continue
            first[key] = here
            kept.append(row)
        log.rows = kept
    return logs


def _raw_rows(path: Path):
    if path.suffix == ".csv":
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            for row in reader:
                if None in row:
                    yield reader.line_num, f"more cells than the header's {len(reader.fieldnames)} columns"
                    continue
                cells = {k.strip(): v.strip() for k, v in row.items() if k is not None and v is not None}
                if any(cells.values()):
                    yield reader.line_num, {k: v for k, v in cells.items() if v != ""}
        return
    for n, text in enumerate(path.read_text().splitlines(), start=1):
        if not text.strip():
            continue
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as err:
            yield n, f"not JSON: {err.msg} (column {err.colno})"
            continue
        yield n, obj if isinstance(obj, dict) else f"a JSON {type(obj).__name__}, not an object"


def normalise_trial(raw: dict) -> dict:
    """Check one row's fields and types; returns a row of ``TRIAL_SCHEMA`` (without file and line)."""
    unknown = sorted(set(raw) - set(LOG_FIELDS))
    if unknown:
        raise BadTrialRow(f"unknown field(s) {unknown}; the fields are {LOG_FIELDS}")
    row = dict.fromkeys(LOG_FIELDS)
    for key in ("task", "platform", "embodiment", "method", "checkpoint", "operator", "ood", "notes", "reference"):
        if raw.get(key) is not None:
            row[key] = _text(raw[key], key)
    missing = [k for k in REQUIRED if not row[k]]
    if missing:
        raise BadTrialRow(f"missing required field(s) {missing}")
    row["embodiment"] = row["embodiment"] or row["platform"]
    row["ood"] = row["ood"] or "in_distribution"
    row["source"] = _text(raw.get("source", "ours"), "source").lower()
    if row["source"] not in SOURCES:
        raise BadTrialRow(f"source must be one of {list(SOURCES)}, got {raw['source']!r}")
    if row["source"] == "published" and not row["reference"]:
        raise BadTrialRow("a published row needs `reference` (where the figures come from)")
    if row["source"] == "ours" and not row["checkpoint"]:
        raise BadTrialRow("a trial of ours needs `checkpoint` (the id of the checkpoint that ran)")
    if raw.get("progress") is not None:
        row["progress"] = _number(raw["progress"], "progress")
        if not 0.0 <= row["progress"] <= 1.0:
            raise BadTrialRow(f"progress must be in [0, 1], got {row['progress']}")
    if raw.get("success") is not None:
        row["success"] = _bool(raw["success"])
    if raw.get("timestamp") is not None:
        row["timestamp"] = _timestamp(raw["timestamp"])
    aggregate = raw.get("trials") is not None or raw.get("successes") is not None
    if aggregate:
        if raw.get("trials") is None or raw.get("successes") is None:
            raise BadTrialRow("an aggregate row needs both `trials` and `successes`")
        if raw.get("success") is not None or raw.get("trial") is not None:
            raise BadTrialRow("a row is either one trial (`trial`, `success`) or an aggregate (`trials`, `successes`)")
        row["trials"] = _integer(raw["trials"], "trials", low=1)
        row["successes"] = _integer(raw["successes"], "successes", low=0)
        if row["successes"] > row["trials"]:
            raise BadTrialRow(f"successes ({row['successes']}) exceed trials ({row['trials']})")
        return row
    if raw.get("trial") is None:
        raise BadTrialRow("missing `trial` (the trial's index), or give `trials` and `successes` for an aggregate")
    row["trial"] = _integer(raw["trial"], "trial", low=1)
    if row["success"] is None:
        if row["progress"] is None:
            raise BadTrialRow("missing `success` (or `progress`)")
        row["success"] = row["progress"] >= 1.0
    elif row["progress"] is not None and row["success"] != (row["progress"] >= 1.0):
        raise BadTrialRow(f"success {row['success']} contradicts progress {row['progress']}")
    row["trials"], row["successes"] = 1, int(row["success"])
    return row


def _text(value, key: str) -> str:
    if isinstance(value, (dict, list, bool)):
        raise BadTrialRow(f"`{key}` must be text, got {json.dumps(value)}")
    return str(value).strip()


def _bool(value) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    words = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}
    if isinstance(value, str) and value.strip().lower() in words:
        return words[value.strip().lower()]
    raise BadTrialRow(f"`success` must be true or false, got {value!r}")


def _number(value, key: str) -> float:
    try:
        out = float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError):
        out = math.nan
    if not math.isfinite(out):
        raise BadTrialRow(f"`{key}` must be a finite number, got {value!r}")
    return out


def _integer(value, key: str, low: int) -> int:
    number = _number(value, key)
    if number != int(number) or number < low:
        raise BadTrialRow(f"`{key}` must be an integer >= {low}, got {value!r}")
    return int(number)


def _timestamp(value) -> dt.datetime:
    try:
        when = dt.datetime.fromisoformat(str(value).strip().replace("Z", "+00:00"))
    except ValueError as err:
        raise BadTrialRow(f"`timestamp` must be ISO 8601 (2026-12-21T14:03:00+00:00), got {value!r}") from err
    if when.tzinfo is None:
        raise BadTrialRow(f"`timestamp` {value!r} has no time zone; add one (+00:00 or Z) so logs from labs compare")
    return when.astimezone(dt.UTC)
