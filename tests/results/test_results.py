"""The results database: per-partition Parquet files and DuckDB views over them."""

import duckdb
import pytest

from dexbev.results import failure_modes, format_table, query, refresh_views, success_grid, write_rows


def test_views_over_partitions_and_an_empty_fixed_table(tmp_path):
    results = tmp_path / "results"
    counts = refresh_views(results)  # nothing written yet: the fixed-schema table exists, empty
    assert counts == {"real_robot": 0, "real_robot_summary": 0}
    write_rows(
        results,
        "sim_evaluation",
        "exp__official",
        [{"robot": "panda", "success": True}, {"robot": "ur5e", "success": False}],
    )
    write_rows(results, "sim_evaluation", "exp__camera", [{"robot": "panda", "success": False}])
    write_rows(
        results, "sim_evaluation", "exp__camera", [{"robot": "panda", "success": True}]
    )  # replaced, not appended
    counts = refresh_views(results)
    assert counts["sim_evaluation"] == 3
    cols, rows = query(
        results / "results.duckdb", "SELECT robot, avg(success::INT) AS rate FROM sim_evaluation GROUP BY 1 ORDER BY 1"
    )
    assert rows == [("panda", 1.0), ("ur5e", 0.0)]
    assert format_table(cols, rows).splitlines()[0] == "| robot | rate |"
    with duckdb.connect(str(results / "results.duckdb"), read_only=True) as con:
        assert con.sql("SELECT count(*) FROM real_robot").fetchall()[0][0] == 0


def test_the_tables_of_a_fresh_storage_say_nothing_is_evaluated_yet(tmp_path, capsys):
    """A results file with no evaluation (a fresh storage, as the result queue's end sees one when a session only
    trained) prints one line and exits 0, and with an evaluation the same command prints the grid."""
    from dexbev.results.__main__ import main

    results = tmp_path / "results"
    refresh_views(results)
    db = results / "results.duckdb"
    assert main([str(db), "--summary", "--failures", "--targets", "conf/targets/suite.yaml"]) == 0
    assert (
        capsys.readouterr().out.strip() == f"{db}: no evaluated episodes yet, so no tables (an evaluation writes them)"
    )
    row = {"experiment": "exp", "task": "lift", "robot": "panda", "condition": "official", "success": True}
    write_rows(results, "sim_evaluation", "exp__official", [row])
    refresh_views(results)
    assert main([str(db)]) == 0 and "| exp | lift | panda | 1/1 = 100% [" in capsys.readouterr().out


def test_partition_names_are_validated(tmp_path):
    with pytest.raises(ValueError, match="invalid results partition"):
        write_rows(tmp_path, "sim_evaluation", "../escape", [])


def test_success_view_has_wilson_intervals(tmp_path):
    import math

    rows = [{"experiment": "e", "robot": "panda", "condition": "official", "success": i < 36} for i in range(50)]
    rows += [{"experiment": "e", "robot": "panda", "condition": "layout", "success": False} for _ in range(20)]
    write_rows(tmp_path, "sim_evaluation", "e__all", rows)
    counts = refresh_views(tmp_path)
    assert counts["sim_success"] == 2
    _, got = query(
        tmp_path / "results.duckdb",
        "SELECT condition, successes, success_pct, wilson_lo_pct, wilson_hi_pct FROM sim_success ORDER BY condition",
    )

    def wilson(k, n, z=1.96):  # the closed form, independently of the SQL
        p = k / n
        centre, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        return 100 * (centre - half) / (1 + z * z / n), 100 * (centre + half) / (1 + z * z / n)

    assert got[0][:2] == ("layout", 0) and got[0][3] == 0.0 and got[0][4] == pytest.approx(wilson(0, 20)[1], abs=0.05)
    lo, hi = wilson(36, 50)
    assert (
        got[1][:3] == ("official", 36, 72.0)
        and got[1][3] == pytest.approx(lo, abs=0.05)
        and got[1][4] == pytest.approx(hi, abs=0.05)
    )
    assert (round(lo, 1), round(hi, 1)) == (58.3, 82.5)
    grid = success_grid(tmp_path / "results.duckdb").splitlines()
    assert grid[0] == (
        "| experiment | task | robot | official | camera | layout | camera+layout | mount | camera+layout+mount |"
    )
    assert grid[2] == "| e |  | panda | 36/50 = 72% [58.3, 82.5] | – | 0/20 = 0% [0.0, 16.1] | – | – | – |"
    assert len(success_grid(tmp_path / "results.duckdb", like="result_%").splitlines()) == 2  # the header only


def test_failure_modes_split_the_failures_by_their_outcome(tmp_path):
    row = {"experiment": "e", "robot": "panda", "condition": "official"}
    outcomes = [
        (True, 0.005, 0.08),
        (False, 0.12, 0.0),
        (False, 0.031, 0.0),
        (False, 0.02, 0.002),
        (False, 0.01, 0.03),
        (False, 0.008, 0.2),
    ]
    write_rows(
        tmp_path,
        "sim_evaluation",
        "e__new",
        [{**row, "success": s, "min_tcp_object_m": d, "max_object_lift_m": z} for s, d, z in outcomes],
    )
    refresh_views(tmp_path)
    db = tmp_path / "results.duckdb"
    write_rows(tmp_path / "old", "sim_evaluation", "e__old", [{**row, "success": False}])
    refresh_views(tmp_path / "old")
    with pytest.raises(ValueError, match="no outcome columns"):
        failure_modes(tmp_path / "old" / "results.duckdb")
    write_rows(
        tmp_path, "sim_evaluation", "e__old", [{**row, "condition": "camera", "success": False}]
    )  # before the columns
    refresh_views(tmp_path)
    # A task with a target: where the lifted object ended tells a wrong placement from one not let go.
    placed = [(False, 0.01, 0.1, 0.15), (False, 0.01, 0.1, 0.01), (False, 0.2, 0.0, 0.25), (True, 0.004, 0.1, 0.0)]
    write_rows(
        tmp_path,
        "sim_evaluation",
        "e__place",
        [
            {
                **row,
                "task": "pick_place",
                "success": s,
                "min_tcp_object_m": d,
                "max_object_lift_m": z,
                "final_target_m": f,
            }
            for s, d, z, f in placed
        ],
    )
    # Since min_tcp_target_m: a missed reach that came to the target went for the wrong object. Rows from before
    # (no such key) are written beside them, and count as missed reaches.
    stacked = [(0.2, 0.01), (0.2, 0.2), (0.01, 0.3), (0.2, None)]
    write_rows(
        tmp_path,
        "sim_evaluation",
        "e__stack",
        [{**row, "task": "stack", "success": False, "max_object_lift_m": 0.0, "min_tcp_object_m": 0.2}]
        + [
            {**row, "task": "stack", "success": False, "min_tcp_object_m": d, "max_object_lift_m": 0.0,
             "final_target_m": 0.1, "min_tcp_target_m": t}
            for d, t in stacked
        ],
    )  # fmt: skip
    refresh_views(tmp_path)
    columns, rows = failure_modes(db)
    assert columns == [
        "experiment",
        "task",
        "robot",
        "condition",
        "episodes",
        "successes",
        "missed_reach",
        "wrong_object",
        "missed_grasp",
        "lifted_not_held",
        "placed_off_target",
        "no_outcome",
    ]
    assert rows == [
        ("e", "", "panda", "camera", 1, 0, 0, 0, 0, 0, 0, 1),
        ("e", "", "panda", "official", 6, 1, 2, 0, 1, 2, 0, 0),
        ("e", "pick_place", "panda", "official", 4, 1, 1, 0, 0, 1, 1, 0),
        ("e", "stack", "panda", "official", 5, 0, 3, 1, 1, 0, 0, 0),
    ]
    assert failure_modes(db, reach_m=0.05)[1][1][6:10] == (1, 0, 2, 2)


def test_rows_with_more_keys_than_the_first_keep_their_columns(tmp_path):
    write_rows(tmp_path, "t", "p", [{"a": 1}, {"a": 2, "b": 0.5}, {"c": "x"}])
    refresh_views(tmp_path)
    _, got = query(tmp_path / "results.duckdb", "SELECT a, b, c FROM t ORDER BY a NULLS LAST")
    assert got == [(1, None, None), (2, 0.5, None), (None, None, "x")]


def test_suite_summary_averages_the_cells_of_each_condition(tmp_path):
    from dexbev.results import suite_summary

    rows = []
    for task, robot, k in [("lift", "panda", 40), ("lift", "ur5e", 30), ("stack", "panda", 20), ("stack", "ur5e", 10)]:
        rows += [
            {"experiment": "s", "task": task, "robot": robot, "condition": "official", "success": i < k}
            for i in range(50)
        ]
    rows += [{"experiment": "s", "task": "lift", "robot": "panda", "condition": "camera+layout", "success": True}]
    write_rows(tmp_path, "sim_evaluation", "s__all", rows)
    refresh_views(tmp_path)
    table = suite_summary(tmp_path / "results.duckdb").splitlines()
    assert table[0] == "| experiment | official % (cells) | camera+layout % (cells) | camera+layout+mount % (cells) |"
    assert table[2] == "| s | 50.0 (4) | 100.0 (1) | – |"  # (80 + 60 + 40 + 20) / 4


def test_targets_are_met_missed_or_pending_from_the_complete_cells(tmp_path):
    from dexbev.results import check_targets

    def cell(exp, task, successes, episodes=10, condition="camera+layout"):
        return [
            {"experiment": exp, "task": task, "robot": "panda", "condition": condition, "success": i < successes}
            for i in range(episodes)
        ]

    rows = cell("ours", "lift", 9) + cell("ours", "stack", 8)  # 90% and 80%: mean 85
    rows += cell("a", "lift", 9) + cell("b", "lift", 7) + cell("a", "stack", 5) + cell("b", "stack", 6)
    rows += cell("ours", "lift", 9, condition="official") + cell("ours", "stack", 9, 9, condition="official")
    rows += cell("head", "lift", 6) + cell("c", "lift", 8) + cell("head", "stack", 10) + cell("c", "stack", 1, 9)
    write_rows(tmp_path, "sim_evaluation", "all", rows)
    refresh_views(tmp_path)
    spec = {
        "episodes": 10,
        "cells": {"lift": ["panda"], "stack": ["panda"]},
        "targets": [
            {"name": "at or above", "model": "ours", "rivals": ["a", "b"], "condition": "camera+layout",
             "lead_points": 0},
            {"name": "20 ahead", "model": "ours", "rivals": ["a", "b"], "condition": "camera+layout",
             "lead_points": 20},
            {"name": "mean", "model": "ours", "condition": "camera+layout", "mean_pct": 85},
            {"name": "mean, one cell short", "model": "ours", "condition": "official", "mean_pct": 50},
            {"name": "one cell in and missed", "model": "head", "rivals": ["c"], "condition": "camera+layout",
             "lead_points": 0},
            {"name": "nothing in", "model": "none", "rivals": ["a"], "condition": "camera+layout", "lead_points": 0},
            {"name": "behind one, the other not in", "model": "ours", "rivals": ["a", "none"],
             "condition": "camera+layout", "lead_points": 20},
            {"name": "ahead of the one in", "model": "ours", "rivals": ["b", "none"], "condition": "camera+layout",
             "lead_points": 0},
        ],
    }  # fmt: skip
    got = {row["target"]: row for row in check_targets(tmp_path / "results.duckdb", spec)}
    # lift: 90 vs best 90 (lead 0); stack: 80 vs best 60 (lead 20)
    assert got["at or above"]["status"] == "met" and got["at or above"]["cells"] == "2/2 met"
    assert got["20 ahead"]["status"] == "missed" and got["20 ahead"]["cells"] == "1/2 met"
    assert got["20 ahead"]["value"] == "worst lift/panda: 90% vs a 90% (+0)"
    assert got["mean"]["status"] == "met" and got["mean"]["value"] == "mean 85.0%"
    assert got["mean, one cell short"]["status"] == "pending" and got["mean, one cell short"]["cells"] == "1/2 in"
    # lift: 60 vs 80 is complete and behind, so missed although stack's rival cell (9 episodes) is not in
    assert got["one cell in and missed"]["status"] == "missed"
    # behind one complete rival is missed whatever the others do; ahead of the ones in is not met yet
    assert got["behind one, the other not in"]["status"] == "missed"
    assert got["ahead of the one in"]["status"] == "pending"
    assert got["ahead of the one in"]["cells"] == "0/2 met (2 ahead of the 1 of 2 rivals in)"
    assert got["nothing in"]["status"] == "pending" and got["nothing in"]["value"] == "–"
    spec["targets"] = [{"name": "half a lead", "model": "ours", "rivals": ["a"], "condition": "official"}]
    with pytest.raises(ValueError, match="target 'half a lead': give either mean_pct, or rivals and lead_points"):
        check_targets(tmp_path / "results.duckdb", spec)


def test_the_suite_targets_file_names_the_suite_experiments():
    from omegaconf import OmegaConf

    from dexbev.config import EvalConfig, conf_dir, experiment_names, load_experiment_config
    from dexbev.results.targets import load_targets

    spec = OmegaConf.create(load_targets(conf_dir() / "targets" / "suite.yaml"))
    ev = load_experiment_config("suite_dexbev").eval
    assert int(spec.episodes) == int(ev.episodes)
    assert sorted((t, r) for t, robots in spec.cells.items() for r in robots) == sorted(
        (t, r) for t, r, _ in EvalConfig.of(load_experiment_config("suite_dexbev")).cells()
    )
    names = set(experiment_names())
    for target in spec.targets:
        assert {target.model, *target.get("rivals", [])} <= names


def test_format_table_writes_seconds_and_losses_without_exponents():
    from dexbev.results import format_table

    table = format_table(["seconds", "loss", "pct"], [(2490.0, 0.012345, 33.333), (1234.56, 1e-5, None)])
    assert table.splitlines()[2:] == ["| 2490 | 0.0123 | 33.3 |", "| 1235 | 1e-05 | None |"]
