"""Where each use of the simulator's seeds lives, so that no demo is ever evaluated on and no reported number is
tuned on: evaluation episodes (reported), tuning and screening episodes (never reported), held-out checks, and
demos, each dataset's own block computed from what it generates (``demo_seed``; ``tests/protocol/test_seeds.py``
checks every config)."""

from __future__ import annotations

import zlib

#: Reported evaluation episodes (``conf/eval/*.yaml``: ``seed`` .. ``seed + episodes``).
EVALUATION = range(1_000, 5_000)
#: Screens and tuning (noise scales, probes, diagnostics): never reported.
TUNING = range(5_000, 10_000)
#: Fresh seeds for a check that no tuning has seen (a reviewer's held-out cells, e.g. 33000..): never tuned on.
HELD_OUT = range(10_000, 1_000_000)
#: Demos: a dataset's seeds are one block of ``DEMO_BLOCK`` from ``DEMO_START`` on (a generator gives up after
#: ``n_episodes * max_attempts_per_episode`` seeds, which must fit the block).
DEMO_START, DEMO_BLOCK, DEMO_BLOCKS = 1_000_000, 1_000, 100_000


def demo_seed(task: str, robot: str, condition: str, n_episodes: int) -> int:
    """The first seed of the demos of ``n_episodes`` episodes of ``task`` on ``robot`` under ``condition``: a block
    picked by a hash of the four, so adding a task, robot or dataset moves no other dataset's seeds. Datasets that
    generate the same four get the same seeds: they are the same demos."""
    key = f"{task}/{robot}/{condition}/{int(n_episodes)}"
    return DEMO_START + DEMO_BLOCK * (zlib.crc32(key.encode()) % DEMO_BLOCKS)


def demo_seeds(seed: int, n_episodes: int, max_attempts_per_episode: int) -> range:
    """Every seed a generator from ``seed`` may use."""
    return range(int(seed), int(seed) + int(n_episodes) * int(max_attempts_per_episode))
