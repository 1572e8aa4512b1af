"""One budget as steps: the cost per step from two short real trainings, and the steps and passes a budget buys
(closed form)."""

import json

import pytest

from dexbev.config import load_experiment_config
from dexbev.data.checks import load_dataset_config
from dexbev.data.stages import dataset_paths
from dexbev.train.budget import budget_minutes, budget_rows, cost_per_step, main, markdown, median_cost
from tests.conftest import SIM_OVERRIDES


def test_the_steps_a_budget_buys_in_closed_form():
    costs = {
        "slow": {"seconds_per_step": 0.5, "batch_size": 32, "samples": 16_000},
        "fast": {"seconds_per_step": 0.25, "batch_size": 32, "samples": 16_000},
    }
    minutes = budget_minutes(costs["slow"], passes=10)  # 5000 steps of 0.5 s
    assert minutes == pytest.approx(5000 * 0.5 / 60)
    slow, fast = budget_rows(costs, minutes)
    assert (slow["steps"], fast["steps"]) == (5000, 10_000)
    assert slow["passes"] == pytest.approx(10.0) and fast["passes"] == pytest.approx(20.0)
    assert fast["samples_per_second"] == pytest.approx(128.0)
    table = markdown([slow, fast], minutes)
    assert table.startswith("Budget: 41.7 CPU-min")
    assert "| `slow` | 32 | 0.500 | 0.500 | 64.0 | 16,000 | 5,000 | 10.0 |" in table


def test_repeated_timings_keep_the_median():
    runs = [{"seconds_per_step": s, "batch_size": 32, "samples": 100} for s in (0.30, 0.21, 0.25)]
    cost = median_cost(runs)
    assert cost["seconds_per_step"] == 0.25 and cost["timings"] == [0.21, 0.25, 0.30] and cost["samples"] == 100
    (row,) = budget_rows({"x": cost}, minutes=1.0)
    assert "| `x` | 32 | 0.250 | 0.210 0.250 0.300 | 128.0 | 100 | 240 | 76.8 |" in markdown([row], 1.0)


def test_a_real_training_is_timed_by_two_short_runs(sim_storage):
    storage, _ = sim_storage
    exp = load_experiment_config("ladder_state", ["train.batch_size=8"])
    paths = dataset_paths(storage, load_dataset_config("sim_lift_panda", SIM_OVERRIDES))
    cost = cost_per_step(exp, [paths], steps=(5, 205))
    index = json.loads((paths.cache / "cache.json").read_text())
    assert cost["batch_size"] == 8 and cost["samples"] == index["samples"]  # the cache's own count
    assert 0 < cost["seconds_per_step"] < 5
    with pytest.raises(ValueError, match="0 < few < more"):
        cost_per_step(exp, [paths], steps=(6, 2))


def test_a_budget_is_minutes_or_passes_not_both(capsys):
    with pytest.raises(SystemExit):
        main(["result_state", "--passes", "1", "--minutes", "3"])  # one of the two, not both
    assert "not allowed with argument" in capsys.readouterr().err
