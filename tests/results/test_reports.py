"""Tab. 1/2/3 and the plots from a results file: cells against counts worked out here and scipy's Wilson
interval; the PNGs are real images; the index names every file."""

import json
import shutil

import pytest
from PIL import Image
from scipy.stats import binomtest

from dexbev.config import load_experiment_config
from dexbev.protocol import TUNING
from dexbev.results import refresh_views, write_rows
from dexbev.results.reports import FILES, read_losses, read_samples_per_step, write_reports
from dexbev.results.trials import read_trial_log
from dexbev.results.views import wilson_interval
from tests.results.test_trials import EXAMPLE

#: (experiment, task, robot, condition) -> successes out of 10
CELLS = {
    ("suite_dexbev", "lift", "panda", "official"): 9,
    ("suite_dexbev", "lift", "ur5e", "official"): 7,
    ("suite_dexbev", "stack", "panda", "official"): 4,
    ("suite_dexbev", "lift", "panda", "camera+layout"): 8,
    ("suite_dexbev", "lift", "ur5e", "camera+layout"): 5,
    ("suite_dexbev", "stack", "panda", "camera+layout"): 3,
    ("suite_ablation_2d", "lift", "panda", "official"): 6,
    ("suite_ablation_2d", "lift", "panda", "camera+layout"): 1,
}


def _results(tmp_path):
    results = tmp_path / "results"
    for (exp, task, robot, condition), k in CELLS.items():
        rows = [
            {"experiment": exp, "task": task, "robot": robot, "condition": condition, "seed": s, "success": s < k}
            for s in range(10)
        ]
        write_rows(results, "sim_evaluation", f"{exp}__{task}__{robot}__{condition.replace('+', '_')}", rows)
    write_rows(results, "real_robot", EXAMPLE.name, read_trial_log(EXAMPLE).rows)
    refresh_views(results)
    return results / "results.duckdb"


def _wilson(k, n):
    ci = binomtest(k, n).proportion_ci(method="wilson")
    return f"[{100 * ci.low:.1f}, {100 * ci.high:.1f}]"


def test_tables_plots_and_index(tmp_path):
    db = _results(tmp_path)
    training = tmp_path / "training"
    for exp, n in (("suite_dexbev", 300), ("suite_ablation_2d", 120)):
        (training / exp).mkdir(parents=True)
        (training / exp / "losses.json").write_text(json.dumps([2.0 / (1 + i / 10) for i in range(n)]))
    losses = read_losses(training, ["suite_dexbev", "suite_ablation_2d", "never_trained"])
    assert sorted(losses) == ["suite_ablation_2d", "suite_dexbev"]
    (training / "suite_dexbev" / "result.json").write_text(json.dumps({"samples_per_step": 64, "world_size": 2}))
    (training / "suite_ablation_2d" / "result.json").write_text(json.dumps({"world_size": 2}))  # before it was kept
    per_step = read_samples_per_step(training, ["suite_dexbev", "suite_ablation_2d", "never_trained"])
    batch = load_experiment_config("suite_ablation_2d").train.batch_size
    assert per_step == {"suite_dexbev": 64, "suite_ablation_2d": 2 * batch}  # recorded, else the config's x processes
    out = write_reports(db, tmp_path / "reports", losses, per_step)
    assert {k: p.name for k, p in out.files.items()} == FILES

    tab1 = out.files["tab1"].read_text()
    dexbev_row = next(line for line in tab1.splitlines() if line.startswith("| suite_dexbev |"))
    cells = [c.strip() for c in dexbev_row.strip("|").split("|")]
    # columns: method, cross-embodiment, lift/panda, lift/ur5e, stack/panda, average
    assert cells[1] == "yes" and cells[2] == f"90.0 {_wilson(9, 10)} (10)" and cells[4] == f"40.0 {_wilson(4, 10)} (10)"
    assert cells[5] == f"**{(90 + 70 + 40) / 3:.1f}**"
    ablation = [c.strip() for c in next(x for x in tab1.splitlines() if "suite_ablation_2d" in x).strip("|").split("|")]
    assert ablation[1] == "no" and ablation[3] == "–"

    tab2 = out.files["tab2"].read_text()
    row = next(line for line in tab2.splitlines() if line.startswith("| suite_dexbev | `camera+layout` |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == f"65.0 {_wilson(13, 20)}"  # lift: both robots pooled, 13/20
    assert cells[3] == f"30.0 {_wilson(3, 10)}" and cells[4] == f"**{(65 + 30) / 2:.1f}**"

    tab3 = out.files["tab3"].read_text()
    assert "published" in tab3 and "Tab. 3" in tab3
    assert f"**28/30 (93.3%) {_wilson(28, 30)}**" in tab3.replace(", ", ", ")

    for key in ("success_by_condition", "success_by_task_robot", "training_loss"):
        with Image.open(out.files[key]) as image:
            assert image.format == "PNG" and image.width > 300 and image.height > 200
    index = out.files["index"].read_text()
    assert all(p.name in index for k, p in out.files.items() if k != "index")
    assert out.mean_success[("suite_dexbev", "official")] == pytest.approx((90 + 70 + 40) / 3)
    assert out.final_loss["suite_dexbev"] == pytest.approx(2.0 / (1 + 299 / 10))  # no training table: the last loss
    write_rows(db.parent, "training", "suite_dexbev", [{"experiment": "suite_dexbev", "final_loss": 0.25}])
    refresh_views(db.parent)
    again = write_reports(db, tmp_path / "reports", losses)
    assert again.final_loss == {"suite_dexbev": 0.25, "suite_ablation_2d": pytest.approx(2.0 / (1 + 119 / 10))}


def test_an_empty_results_file_still_reports(tmp_path):
    refresh_views(tmp_path / "results")
    out = write_reports(tmp_path / "results" / "results.duckdb", tmp_path / "reports")
    assert "No `official` evaluation" in out.files["tab1"].read_text()
    assert "No trial logs yet" in out.files["tab3"].read_text()
    assert "success_by_condition" not in out.files and out.files["training_loss"].is_file()


def test_cli_writes_the_same_files(tmp_path, capsys):
    from dexbev.results.reports import main

    db = _results(tmp_path)
    shutil.rmtree(tmp_path / "reports", ignore_errors=True)
    assert main([str(db), "--out", str(tmp_path / "reports")]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(printed) == sorted(str(tmp_path / "reports" / f) for f in FILES.values())


def test_cells_on_the_tuning_seeds_stay_out_of_the_reports(tmp_path):
    results = tmp_path / "results"
    for exp, first in (("suite_dexbev", 1000), ("screen_dexbev", TUNING.start)):  # a reported row and a screen's
        rows = [
            {"experiment": exp, "task": "lift", "robot": "panda", "condition": "official", "seed": first + i,
             "success": i < 3}
            for i in range(30)
        ]  # fmt: skip
        write_rows(results, "sim_evaluation", f"{exp}__lift__panda__official", rows)
    refresh_views(results)
    out = write_reports(results / "results.duckdb", tmp_path / "reports")
    tab1, tab2 = out.files["tab1"].read_text(), out.files["tab2"].read_text()
    assert f"| suite_dexbev | no | 10.0 {_wilson(3, 30)} (30) |" in tab1  # one robot: no cross-embodiment
    assert "screen_dexbev" not in tab1 + tab2 and set(out.mean_success) == {("suite_dexbev", "official")}


@pytest.mark.parametrize("n", [1, 7, 10, 20, 30, 50, 60, 150])
def test_the_wilson_interval_at_none_and_all_successes(n):
    z = 1.96  # closed forms: [0, z²/(n+z²)] for 0 of n and [n/(n+z²), 1] for n of n
    lo, hi = wilson_interval(0, n)
    assert f"{lo:.1f}" == "0.0" and hi == pytest.approx(100 * z * z / (n + z * z))
    lo, hi = wilson_interval(n, n)
    assert lo == pytest.approx(100 * n / (n + z * z)) and f"{hi:.1f}" == "100.0" and hi <= 100.0
