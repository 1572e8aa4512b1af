"""The results database: per-partition Parquet files and DuckDB views over them."""

import duckdb
import pytest

from dexbev.results import format_table, query, refresh_views, write_rows


def test_views_over_partitions_and_an_empty_fixed_table(tmp_path):
    results = tmp_path / "results"
    counts = refresh_views(results)  # nothing written yet: the fixed-schema table exists, empty
    assert counts == {"real_robot": 0}
    write_rows(results, "sim_evaluation", "exp__official", [{"robot": "panda", "success": True}, {"robot": "ur5e", "success": False}])
    write_rows(results, "sim_evaluation", "exp__camera", [{"robot": "panda", "success": False}])
    write_rows(results, "sim_evaluation", "exp__camera", [{"robot": "panda", "success": True}])  # replaced, not appended
    counts = refresh_views(results)
    assert counts["sim_evaluation"] == 3
    cols, rows = query(results / "results.duckdb", "SELECT robot, avg(success::INT) AS rate FROM sim_evaluation GROUP BY 1 ORDER BY 1")
    assert rows == [("panda", 1.0), ("ur5e", 0.0)]
    assert format_table(cols, rows).splitlines()[0] == "| robot | rate |"
    with duckdb.connect(str(results / "results.duckdb"), read_only=True) as con:
        assert con.sql("SELECT count(*) FROM real_robot").fetchall()[0][0] == 0


def test_partition_names_are_validated(tmp_path):
    with pytest.raises(ValueError, match="invalid results partition"):
        write_rows(tmp_path, "sim_evaluation", "../escape", [])
