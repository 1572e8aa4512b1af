from dexbev.sim.expert_success import table


def test_success_table_counts_per_cell():
    rows = [
        {"task": "lift", "robot": "panda", "condition": "official", "success": True},
        {"task": "lift", "robot": "panda", "condition": "official", "success": False},
        {"task": "lift", "robot": "panda", "condition": "camera", "success": True},
        {"task": "stack", "robot": "ur5e", "condition": "official", "success": True},
    ]
    text = table(rows).splitlines()
    assert text[0] == "| task | robot | official | camera |"
    assert text[2] == "| lift | panda | 50% (1/2) | 100% (1/1) |"
    assert text[3] == "| stack | ur5e | 100% (1/1) |  |"


def test_the_expert_is_a_row_of_the_results_tables_beside_a_policy(tmp_path):
    """`results=`: real expert episodes written as sim_evaluation rows, one partition per condition, read by the
    same DuckDB views as a policy's rows (whose dataset column is a string where the expert's is null)."""
    from dexbev.results import refresh_views, success_grid, write_rows
    from dexbev.sim.expert_success import evaluate, write_evaluation_rows

    episodes = evaluate(["lift"], ["panda"], ["official", "camera+layout"], 1, 1000, tmp_path / "expert.jsonl")
    written = write_evaluation_rows(episodes, tmp_path / "results", "suite_expert")
    assert sorted(p.name for p in written) == ["suite_expert__camera_layout.parquet", "suite_expert__official.parquet"]
    policy = {**{k: v for k, v in episodes[0].items() if k != "perturbation"}, "success": False}
    policy.update(experiment="suite_dexbev", dataset="sim_lift_panda_100", checkpoint="c.pt", checkpoint_steps=5)
    write_rows(tmp_path / "results", "sim_evaluation", "suite_dexbev__official", [policy])
    counts = refresh_views(tmp_path / "results")
    assert counts["sim_evaluation"] == 3
    grid = success_grid(tmp_path / "results" / "results.duckdb", "suite_%", ("official", "camera+layout"))
    expected = ["1/1" if e["success"] else "0/1" for e in episodes]
    assert f"| suite_expert | lift | panda | {expected[0]} = " in grid and f" | {expected[1]} = " in grid
    assert "| suite_dexbev | lift | panda | 0/1 = 0% " in grid
