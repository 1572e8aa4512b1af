"""The layout screen's reading per cell (dexbev.diagnostics.layout_parts.ladder), on rows written out by hand."""

from dexbev.diagnostics.layout_parts import SCREEN, ladder


def _row(condition, robot, success, closest, lift):
    return {"condition": condition, "robot": robot, "success": success, "min_tcp_object_m": closest,
            "max_object_lift_m": lift}  # fmt: skip


def test_the_ladder_counts_reach_lift_and_the_failures_closest_approach():
    rows = [
        _row("layout.table_tilt", "panda", True, 0.01, 0.2),
        _row("layout.table_tilt", "panda", False, 0.02, 0.005),  # reached, not lifted
        _row("layout.table_tilt", "panda", False, 0.06, 0.0),  # missed the reach
        _row("layout.table_tilt", "panda", False, None, None),  # evaluated before the outcome columns
        _row("official", "panda", True, 0.01, 0.25),
    ]
    got = ladder(rows, reach_m=0.03, lift_m=0.01)
    assert [g[0] for g in got] == ["official", "layout.table_tilt"]  # the screen's order, not the rows'
    assert got[1] == ("layout.table_tilt", "panda", "1/4 = 25% [5, 70]", "50%", "25%", "4.0")
    assert got[0][2:] == ("1/1 = 100% [21, 100]", "100%", "100%", "–")
    assert SCREEN[:2] == ("official", "layout") and len(SCREEN) == 8
