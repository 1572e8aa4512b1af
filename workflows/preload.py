"""What the multiprocess executor's forkserver imports before it forks a process for each step: the graph, built
(``workflows.definitions.defs``, kept per process), and the libraries the data stages use, so that a step's process
starts with both instead of importing and building them again."""

import contextlib

import dexbev.data.ingest  # noqa: F401  the raw stage's sources and writers
from workflows.definitions import defs

# A graph that does not build here fails in the step's own process, which says why: the forkserver must start.
with contextlib.suppress(Exception):
    defs()
