"""What a killed writer leaves never reaches a committed store, committed files get the umask's mode,
and a full disk is an error that names the file."""

import errno
import os

import duckdb
import numpy as np
import pytest

from dexbev.config import replace_sections
from dexbev.data.cache_build import build_cache
from dexbev.data.ingest import ingest
from dexbev.data.stages import cache_hash, raw_hash
from dexbev.data.store import EpisodeStore
from dexbev.io import DiskFullError, PartialDir
from tests.data.test_bad_input import _copy_source, _lerobot_mapping


@pytest.fixture
def lerobot_cfg(sim_storage, sim_cfg, tmp_path):
    root = _copy_source(sim_storage, tmp_path)
    return replace_sections(sim_cfg, source=dict(_lerobot_mapping(root, cameras=("agentview", "robot0_eye_in_hand"))))


def test_a_killed_writers_temporaries_are_not_committed(lerobot_cfg, tmp_path):
    target = tmp_path / "raw"
    partial = PartialDir(target, raw_hash(lerobot_cfg)).path
    (partial / "episodes").mkdir(parents=True)
    # What `kill -9` mid-write leaves: a half-written temp episode (atomic_path's name) in the partial folder.
    (partial / "episodes" / ".episode_000001.parquet.k9x2a.tmp.parquet").write_bytes(b"PAR1 half written")
    store = ingest(lerobot_cfg, target, tmp_path / "work", progress=False)
    assert sorted(p.name for p in (target / "episodes").iterdir()) == [
        "episode_000000.parquet",
        "episode_000001.parquet",
    ]
    frames = duckdb.sql(f"SELECT count(*) FROM '{store.parquet_glob}'").fetchall()[0][0]  # the README's query works
    assert frames == store.info.n_frames


def test_a_killed_shard_writer_leaves_nothing_in_the_cache(sim_storage, sim_cfg, tmp_path):
    _, out = sim_storage
    aligned = out["aligned"]
    partial = PartialDir(tmp_path / "cache", cache_hash(sim_cfg, aligned.info.config_hash)).path
    junk = partial / "shards" / ".episode_000000.tmp-4242"
    junk.mkdir(parents=True)
    np.save(junk / "bev_rgb.npy", np.zeros(3))
    build_cache(sim_cfg, aligned, tmp_path / "cache", workers=1, progress=False)
    names = sorted(p.name for p in (tmp_path / "cache" / "shards").iterdir())
    assert names == [f"episode_{e['index']:06d}" for e in aligned.info.episodes]


def test_committed_files_have_the_umasks_mode(lerobot_cfg, tmp_path):
    old = os.umask(0o022)
    try:
        store = ingest(lerobot_cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    finally:
        os.umask(old)
    for path in [store.root / "dataset.json", *store.episode_files]:
        assert oct(path.stat().st_mode & 0o777) == oct(0o644), path


def test_a_full_disk_names_the_file_and_the_partial_folder(lerobot_cfg, tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    from dexbev.data import store as store_module

    calls = {"n": 0}
    real = pq.write_table

    def write_until_full(table, where, **kw):
        calls["n"] += 1
        if calls["n"] == 2:  # the disk fills up while the second episode is written
            with open(where, "wb") as f:
                f.write(b"PAR1")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(table, where, **kw)

    monkeypatch.setattr(store_module.pq, "write_table", write_until_full)
    with pytest.raises(
        DiskFullError,
        match=r"no space left on the device writing .*episode_000001.parquet .*MB free.*"
        r"the partial folder .*\.raw\.partial-\w+ \(\d+\.\d MB\) holds the work done so far",
    ):
        ingest(lerobot_cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    partial = PartialDir(tmp_path / "raw", raw_hash(lerobot_cfg)).path
    assert [p.name for p in (partial / "episodes").iterdir()] == ["episode_000000.parquet"]  # no temp file left
    monkeypatch.undo()
    store = ingest(lerobot_cfg, tmp_path / "raw", tmp_path / "work", progress=False)  # space freed: it resumes
    assert len(store) == 2 and isinstance(EpisodeStore(tmp_path / "raw"), EpisodeStore)


INGEST_SCRIPT = """
import json, sys
from omegaconf import OmegaConf
from dexbev.data.ingest import ingest
ingest(OmegaConf.create(json.loads(sys.argv[1])), sys.argv[2], sys.argv[3], progress=False)
"""


def test_a_killed_ingest_leaves_no_scratch_after_its_rerun(lerobot_cfg, tmp_path):
    """SIGKILL during a real ingest skips the `finally` that deletes the Hugging Face scratch cache; the rerun
    reclaims it (its owner is gone) and finishes the store."""
    import json
    import signal
    import subprocess
    import sys
    import time

    from omegaconf import OmegaConf

    work, target = tmp_path / "work", tmp_path / "raw"
    config = json.dumps(OmegaConf.to_container(lerobot_cfg, resolve=True))
    proc = subprocess.Popen([sys.executable, "-c", INGEST_SCRIPT, config, str(target), str(work)])
    deadline = time.time() + 120
    while not list(work.glob("hf-datasets-*")) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    time.sleep(0.5)  # inside the ingest, lerobot loading into the scratch cache
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    left = list(work.glob("hf-datasets-*"))
    assert proc.returncode == -signal.SIGKILL and left, "the kill came too late to leave a scratch folder"
    store = ingest(lerobot_cfg, target, work, progress=False)
    assert list(work.glob("hf-datasets-*")) == [] and len(store) == 2
