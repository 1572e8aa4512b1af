"""Results integrity, with real processes and a real DuckDB file: a rerun replaces a partition's rows, parallel
writers lose none, and a writer killed mid-way leaves the previous rows readable."""

import multiprocessing as mp
import os
import signal
import time

import duckdb

from dexbev.results import refresh_views, write_rows


def _rows(experiment: str, condition: str, n: int, success: bool = True) -> list[dict]:
    return [
        {
            "experiment": experiment,
            "task": "lift",
            "robot": "panda",
            "condition": condition,
            "seed": 1000 + i,
            "success": success,
        }
        for i in range(n)
    ]


def _count(db, where="true") -> int:
    with duckdb.connect(str(db), read_only=True) as con:
        return con.sql(f"SELECT count(*) FROM sim_evaluation WHERE {where}").fetchall()[0][0]


def test_rerunning_a_partition_replaces_its_rows(tmp_path):
    results = tmp_path / "results"
    write_rows(results, "sim_evaluation", "exp__official", _rows("exp", "official", 50, success=False))
    write_rows(results, "sim_evaluation", "exp__camera", _rows("exp", "camera", 50))
    refresh_views(results)
    write_rows(results, "sim_evaluation", "exp__official", _rows("exp", "official", 50, success=True))  # the rerun
    refresh_views(results)
    db = results / "results.duckdb"
    assert _count(db) == 100 and _count(db, "condition = 'official' AND success") == 50
    with duckdb.connect(str(db), read_only=True) as con:
        assert con.sql("SELECT episodes FROM sim_success WHERE condition = 'official'").fetchall() == [(50,)]


def _write_partition(results, condition, n, start):
    start.wait()
    for _ in range(5):  # each writer rewrites its own partition several times, all at once with the others
        write_rows(results, "sim_evaluation", f"exp__{condition}", _rows("exp", condition, n))
        refresh_views(results, results / f"view_{condition}.duckdb")


def test_parallel_evaluations_lose_no_rows(tmp_path):
    results = tmp_path / "results"
    ctx = mp.get_context("spawn")
    start = ctx.Event()
    conditions = ["official", "camera", "layout", "camera_layout"]
    procs = [ctx.Process(target=_write_partition, args=(results, c, 40 + i, start)) for i, c in enumerate(conditions)]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(timeout=120)
        assert p.exitcode == 0
    refresh_views(results)
    assert _count(results / "results.duckdb") == sum(40 + i for i in range(4))


def _write_forever(results):
    big = _rows("exp", "official", 400_000, success=False)
    while True:
        write_rows(results, "sim_evaluation", "exp__official", big)


def test_a_writer_killed_mid_way_leaves_the_previous_rows(tmp_path):
    results = tmp_path / "results"
    write_rows(results, "sim_evaluation", "exp__official", _rows("exp", "official", 50))
    refresh_views(results)
    folder = results / "sim_evaluation"
    proc = mp.get_context("spawn").Process(target=_write_forever, args=(results,))
    proc.start()
    deadline = time.time() + 120
    while not [p for p in folder.iterdir() if p.name.startswith(".")] and time.time() < deadline:
        time.sleep(0.01)  # until its temporary file exists: it is writing
    os.kill(proc.pid, signal.SIGKILL)
    proc.join()
    final = folder / "exp__official.parquet"
    if _count_file(final) != 50:  # the writer finished one rename before the kill: then it is all the new rows
        assert _count_file(final) == 400_000
    refresh_views(results)  # the killed writer's temporary file is not read as a partition
    assert _count(results / "results.duckdb") == _count_file(final)


def _count_file(path) -> int:
    import pyarrow.parquet as pq

    return pq.ParquetFile(path).metadata.num_rows
