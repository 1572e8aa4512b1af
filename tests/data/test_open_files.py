"""A dataset over many BEV caches keeps one file open per field and shard (a suite's six caches: thousands, past the
common default soft limit of 1024 open files): it raises the process's soft limit as far as the hard limit allows,
and says what to raise where that is too low."""

import subprocess
import sys
import textwrap

CHILD = textwrap.dedent(
    """
    import resource, sys
    from pathlib import Path
    soft, hard = int(sys.argv[2]), int(sys.argv[3])
    hard = resource.getrlimit(resource.RLIMIT_NOFILE)[1] if hard < 0 else hard  # -1: the hard limit as it is
    resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
    from dexbev.data.loader import BevCacheDataset
    try:
        ds = BevCacheDataset([sys.argv[1]] * 8, views=True)  # eight times one cache: 8 x its shards' files
    except OSError as err:
        print("ERROR", err)
        raise SystemExit(0)
    samples = [ds[i] for i in range(0, len(ds), 7)]  # every shard's files opened
    opened = len(list(Path("/proc/self/fd").iterdir()))
    print("OK", resource.getrlimit(resource.RLIMIT_NOFILE)[0], opened, len(samples))
    """
)


def _child(cache, soft: int, hard: int) -> str:
    args = [sys.executable, "-c", CHILD, str(cache), str(soft), str(hard)]
    out = subprocess.run(args, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Exception ignored" not in out.stderr, out.stderr[-2000:]  # the rows' files close quietly at exit too
    return out.stdout.strip().splitlines()[-1]


def test_the_soft_limit_is_raised_to_fit_the_files_a_dataset_keeps_open(sim_storage):
    storage, _ = sim_storage
    cache = storage / "cache" / "sim_lift_panda"
    word, soft, opened, _ = _child(cache, 64, -1).split()
    assert word == "OK" and int(opened) > 64 and int(soft) >= int(opened)  # more files open than the old soft limit


def test_a_hard_limit_too_low_is_named_with_what_to_raise(sim_storage):
    storage, _ = sim_storage
    line = _child(storage / "cache" / "sim_lift_panda", 64, 128)
    assert line.startswith("ERROR") and "the hard limit on open files" in line and "ulimit -Hn" in line, line
