"""Partitions of the graph: one per dataset (dynamic: `conf/dataset/` is watched by a sensor) and
one per benchmark condition."""

import dagster as dg

from dexbev.protocol import CONDITIONS

#: Keys are the file names in conf/dataset/ (validated slugs: no `/`, `..`, `,` or `|`).
dataset_partitions = dg.DynamicPartitionsDefinition(name="dataset")
#: The benchmark's conditions (dexbev.protocol.CONDITIONS): the paper's four, then the wrist mount's.
condition_partitions = dg.StaticPartitionsDefinition(list(CONDITIONS))
