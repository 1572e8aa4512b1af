"""Pieces every asset module shares: automation conditions and metadata helpers."""

from __future__ import annotations

import base64
import warnings
from pathlib import Path

import dagster as dg

from assets.partitions import dataset_partitions

#: Data stages: materialise when upstream changes, and recompute everything present when the code changes
#: (`eager()` alone ignores code versions).
DATA_STAGE = (
    dg.AutomationCondition.eager() | (dg.AutomationCondition.code_version_changed() & ~dg.AutomationCondition.missing())
).with_label("eager | (code_version_changed & ~missing)")
#: Results views: refresh once per settled change: on any upstream update (even while other partitions are
#: missing), but only when no upstream stage is requested or running, so a dataset's whole chain landing
#: (data stages, training, six evaluations) refreshes them once, after its last stage, not after each.
REFRESH = (
    (dg.AutomationCondition.newly_missing() | dg.AutomationCondition.any_deps_updated()).since_last_handled()
    & ~dg.AutomationCondition.any_deps_match(
        dg.AutomationCondition.will_be_requested() | dg.AutomationCondition.in_progress()
    )
    & ~dg.AutomationCondition.in_progress()
).with_label("once_upstream_settles")


def data_stage(upstream, kinds: set[str], code_version: str = "1"):
    """The decorator of a per-dataset stage: dataset partitions, the data-stage automation, the `data` group."""
    return dg.asset(
        partitions_def=dataset_partitions,
        deps=[upstream] if upstream is not None else [],
        automation_condition=DATA_STAGE,
        group_name="data",
        code_version=code_version,
        kinds=kinds,
    )


def data_stage_graph(upstream, kinds: set[str], code_version: str = "1"):
    """``data_stage`` for a stage that runs as a graph of steps (shards fanned out to the executor, then a commit):
    the upstream stage is its ``upstream`` input (an ordering, no value)."""
    return dg.graph_asset(
        partitions_def=dataset_partitions,
        ins={"upstream": dg.AssetIn(key=upstream.key, dagster_type=dg.Nothing)},
        automation_condition=DATA_STAGE,
        group_name="data",
        code_version=code_version,
        kinds=kinds,
    )


def stage_output(data_version: str, metadata: dict) -> dg.Output:
    """The commit step's output of a graph-backed stage: no value (its files are the product), the stage's hash as
    its data version, and its metadata. (``Output(data_version=...)`` is a Dagster beta parameter; its warning would
    print on every materialisation.)"""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=dg.BetaWarning)
        return dg.Output(None, data_version=dg.DataVersion(data_version), metadata=metadata)


def mapping_key(kind: str, items: list[int]) -> str:
    """A shard's name among the steps, e.g. ``episodes_0_9``."""
    return f"{kind}_{items[0]}_{items[-1]}"


def png_markdown(path: str | Path, alt: str) -> dg.MetadataValue:
    """An inline PNG for the Dagster UI's metadata panel."""
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return dg.MetadataValue.md(f"![{alt}](data:image/png;base64,{data})")


def markdown_table(rows: list[dict], columns: list[str]) -> dg.MetadataValue:
    from dexbev.results import format_table

    return dg.MetadataValue.md(format_table(columns, [tuple(r.get(c, "") for c in columns) for r in rows]))
