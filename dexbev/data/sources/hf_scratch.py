"""The scratch Hugging Face ``datasets`` cache of a LeRobot read, and its reclaiming after a crash."""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from dexbev.io import pid_alive

SCRATCH_PREFIX = "hf-datasets-"


@contextmanager
def scratch_hf_cache(parent: str | Path):
    """Point Hugging Face ``datasets``' cache at a fresh folder under ``parent`` while the block runs, then delete it.

    ``LeRobotDataset`` loads its parquet files with ``datasets.load_dataset``, which copies them into an Arrow cache
    (by default under ``~/.cache/huggingface/datasets``) that nothing reads again: ingesting one 100-episode sim
    dataset left 1-2.5 GB there, and the caches of a few sessions filled the disk. The folder is named after its
    owner (``hf-datasets-<host>-<pid>-<random>``), so a process killed before its ``finally`` leaves a folder the
    next one reclaims (``sweep_stale_scratch``)."""
    import datasets

    Path(parent).mkdir(parents=True, exist_ok=True)
    sweep_stale_scratch(parent)
    owner = f"{SCRATCH_PREFIX}{_host()}-{os.getpid()}-"
    scratch = Path(tempfile.mkdtemp(prefix=owner, dir=parent))
    before = datasets.config.HF_DATASETS_CACHE
    datasets.config.HF_DATASETS_CACHE = scratch
    try:
        yield scratch
    finally:
        datasets.config.HF_DATASETS_CACHE = before
        shutil.rmtree(scratch, ignore_errors=True)


def sweep_stale_scratch(parent: str | Path) -> list[Path]:
    """Delete the scratch caches under ``parent`` whose owner is gone: a process of this host that no longer runs,
    or a folder of the older, unowned naming (``hf-datasets-<random>``). Another host's folders are left alone
    (its processes cannot be seen from here). Returns what was deleted."""
    gone = []
    for folder in Path(parent).glob(f"{SCRATCH_PREFIX}*"):
        host, _, rest = folder.name.removeprefix(SCRATCH_PREFIX).rpartition("-")[0].rpartition("-")
        owned = host and rest.isdigit()
        if owned and (host != _host() or pid_alive(int(rest))):
            continue
        shutil.rmtree(folder, ignore_errors=True)
        gone.append(folder)
    return gone


def _host() -> str:
    return "".join(c if c.isalnum() else "_" for c in os.uname().nodename) or "host"
