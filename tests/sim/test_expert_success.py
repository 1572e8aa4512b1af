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
