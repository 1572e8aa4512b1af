"""Real-robot trial logs: the format's rows, bad rows reported by file and line, and Tab. 3's cells from DuckDB
against scipy's Wilson interval."""

import json
import shutil
from pathlib import Path

import pytest
from scipy.stats import binomtest

from dexbev.results import query, refresh_views, write_rows
from dexbev.results.trials import log_files, normalise_trial, read_trial_log

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "trials" / "published_dexbev_paper_tab3.jsonl"
OURS = {"task": "lift", "platform": "panda_lab", "method": "dexbev", "checkpoint": "result_dexbev@f8a49e6"}


def test_trial_rows_and_their_defaults():
    row = normalise_trial({**OURS, "trial": 3, "success": "yes", "timestamp": "2026-12-21T15:03:00+01:00"})
    assert (row["trials"], row["successes"], row["success"]) == (1, 1, True)
    assert row["embodiment"] == "panda_lab" and row["ood"] == "in_distribution" and row["source"] == "ours"
    assert row["timestamp"].isoformat() == "2026-12-21T14:03:00+00:00"
    partial = normalise_trial({**OURS, "trial": 4, "progress": 0.5})
    assert (partial["success"], partial["successes"], partial["progress"]) == (False, 0, 0.5)
    assert normalise_trial({**OURS, "trial": 5, "progress": 1})["success"] is True


@pytest.mark.parametrize(
    "row, message",
    [
        ({"platform": "a", "method": "m", "trial": 1, "success": True, "checkpoint": "c"}, "missing required"),
        ({**OURS, "trial": 0, "success": True}, "`trial` must be an integer >= 1"),
        ({**OURS, "trial": 1.5, "success": True}, "`trial` must be an integer"),
        ({**OURS, "trial": 1, "success": "maybe"}, "`success` must be true or false"),
        ({**OURS, "trial": 1}, "missing `success`"),
        ({**OURS, "trial": 1, "success": True, "progress": 0.4}, "contradicts progress"),
        ({**OURS, "trial": 1, "progress": 1.2}, r"progress must be in \[0, 1\]"),
        ({**OURS, "trial": 1, "success": True, "timestamp": "2026-12-21 14:03"}, "has no time zone"),
        ({**OURS, "trial": 1, "success": True, "timestamp": "yesterday"}, "ISO 8601"),
        ({**OURS, "trial": 1, "success": True, "sucess": True}, r"unknown field\(s\) \['sucess'\]"),
        ({**OURS, "trials": 30}, "needs both `trials` and `successes`"),
        ({**OURS, "trials": 30, "successes": 31}, "exceed trials"),
        ({**OURS, "trials": 30, "successes": 3, "trial": 1}, "either one trial"),
        ({**OURS, "trials": 30, "successes": 3, "source": "published"}, "needs `reference`"),
        ({**OURS, "trial": 1, "success": True, "source": "theirs"}, "source must be one of"),
        ({"task": "lift", "platform": "p", "method": "m", "trial": 1, "success": True}, "needs `checkpoint`"),
    ],
)
def test_bad_rows_say_what_is_wrong(row, message):
    from dexbev.results.trials import BadTrialRow

    with pytest.raises(BadTrialRow, match=message):
        normalise_trial(row)


def test_a_bad_row_names_file_and_line_and_the_good_rows_stay(tmp_path):
    log = tmp_path / "day1.jsonl"
    lines = [
        json.dumps({**OURS, "trial": 1, "success": True}),
        "",
        "{not json",
        json.dumps({**OURS, "trial": 2, "success": "sometimes"}),
        json.dumps([1, 2]),
        json.dumps({**OURS, "trial": 3, "success": False}),
    ]
    log.write_text("\n".join(lines) + "\n")
    out = read_trial_log(log)
    assert [r["trial"] for r in out.rows] == [1, 3] and [r["line"] for r in out.rows] == [1, 6]
    assert [m.split(": ", 1)[0] for m in out.problems] == [f"{log}:3", f"{log}:4", f"{log}:5"]
    assert "not JSON" in out.problems[0] and "a JSON list" in out.problems[2]


def test_csv_logs_read_like_jsonl(tmp_path):
    log = tmp_path / "bench.csv"
    log.write_text(
        "task,platform,method,checkpoint,trial,success,operator,ood,notes\n"
        "lift,panda_lab,dexbev,ck1,1,1,ana,,\n"
        "lift,panda_lab,dexbev,ck1,2,no,ana,moved_camera,cube slipped\n"
        "lift,panda_lab,dexbev,ck1,3,true,ana,,,extra\n"
        ",,,,,,,,\n"
    )
    out = read_trial_log(log)
    assert [(r["trial"], r["success"], r["ood"]) for r in out.rows] == [
        (1, True, "in_distribution"),
        (2, False, "moved_camera"),
    ]
    assert out.problems == [f"{log}:4: more cells than the header's 9 columns"]
    (tmp_path / ".hidden.csv").write_text("x\n")
    (tmp_path / "readme.txt").write_text("x\n")
    assert log_files(tmp_path) == [log]


def test_published_example_gives_the_papers_tab3_with_wilson_intervals(tmp_path):
    """The committed example log holds the paper's Tab. 3 counts; the summary view gives them back, with
    scipy's Wilson interval, and labels them published."""
    folder = tmp_path / "trials"
    folder.mkdir()
    shutil.copy(EXAMPLE, folder)
    out = read_trial_log(folder / EXAMPLE.name)
    assert out.problems == [] and len(out.rows) == 15
    write_rows(tmp_path / "results", "real_robot", EXAMPLE.name, out.rows)
    ours = []
    for i in range(1, 11):
        ours.append({**normalise_trial({**OURS, "trial": i, "success": i <= 7}), "log_file": "x", "line": i})
    write_rows(tmp_path / "results", "real_robot", "ours.jsonl", ours)
    refresh_views(tmp_path / "results")
    cols, rows = query(tmp_path / "results" / "results.duckdb", "FROM real_robot_summary")
    named = [dict(zip(cols, r)) for r in rows]
    cells = {(c["task"], c["platform"], c["method"]): c for c in named}
    paper = {("fold_mailer_box", "agilex"): (13, 17, 23), ("handover_book", "dexforce_w1"): (12, 21, 28)}
    for (task, platform), counts in paper.items():
        for method, k in zip(("pi0", "x_vla", "dexbev"), counts):
            cell = cells[(task, platform, method)]
            assert (cell["trials"], cell["successes"], cell["source"]) == (30, k, "published")
            assert "Tab. 3" in cell["reference"]
            ci = binomtest(k, 30).proportion_ci(method="wilson")
            assert cell["wilson_lo_pct"] == pytest.approx(100 * ci.low, abs=0.05)
            assert cell["wilson_hi_pct"] == pytest.approx(100 * ci.high, abs=0.05)
    lab = cells[("lift", "panda_lab", "dexbev")]
    assert (lab["trials"], lab["successes"], lab["success_pct"], lab["source"]) == (10, 7, 70.0, "ours")
    assert len(rows) == 16
