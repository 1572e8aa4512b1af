"""The benchmark's vocabulary (``dexbev.protocol``): conditions are combinations of atoms drawn in one order, the
tasks are conf/benchmark's files, and every task has a scripted expert's plan."""

import numpy as np
import pytest

from dexbev.config import conf_dir
from dexbev.protocol import ATOMS, CONDITIONS, HEADLINE_CONDITIONS, OFFICIAL, atoms, check_condition, task_names


def test_each_condition_is_a_combination_of_atoms_in_draw_order():
    assert atoms(OFFICIAL) == ()
    assert atoms("camera+layout") == ("layout", "camera")  # the layout is drawn first, whatever the name's order
    assert atoms("camera+layout+mount") == ATOMS
    for condition in CONDITIONS[1:]:
        assert set(atoms(condition)) == set(condition.split("+"))
    assert set(HEADLINE_CONDITIONS) <= set(CONDITIONS)
    with pytest.raises(ValueError, match=r"unknown benchmark condition 'lighting'; expected one of \('official'"):
        check_condition("lighting")


def test_the_tasks_are_the_benchmark_configs_and_each_has_an_expert():
    from dexbev.sim.experts import PLANS

    assert task_names() == tuple(sorted(p.stem for p in (conf_dir() / "benchmark").glob("*.yaml")))
    assert "pick_place" in task_names()
    assert set(PLANS) == set(task_names())


def test_a_combined_condition_keeps_the_draws_of_its_first_atoms():
    from dexbev.sim.benchmark import BenchmarkEnv

    with BenchmarkEnv("lift", "panda", image_size=(64, 64)) as env:
        env.reset(11, "camera+layout", render=False)
        both = env.perturbation.to_dict()
        env.reset(11, "camera+layout+mount", render=False)
        all_three = env.perturbation.to_dict()
        env.reset(11, "layout", render=False)
        layout = env.perturbation.to_dict()
    for key in ("base", "scene", "camera"):
        assert all_three[key] == both[key]
    assert both["base"] == layout["base"] and both["scene"] == layout["scene"]
    assert layout["camera"] is None and both["mounts"] == {} and all_three["mounts"]
    assert np.isfinite(all_three["camera"]["azimuth_deg"])
