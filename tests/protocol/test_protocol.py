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


def test_a_layout_part_keeps_only_its_share_of_the_draw():
    from dexbev.protocol import LAYOUT_PART_CONDITIONS, LAYOUT_PARTS, layout_part
    from dexbev.sim.perturbation import RigidMutation, layout_part_of

    base, scene = (
        RigidMutation([0.01, -0.02, 0.03], [1.0, -2.0, 3.0]),
        RigidMutation([0.04, 0.05, -0.06], [4.0, 5.0, -1.0]),
    )
    parts = {p: layout_part_of(base, scene, p) for p in LAYOUT_PARTS}
    # the parts add up to the whole draw, each component in exactly one part (table_height is within table_shift)
    total = lambda key, attr: np.sum([getattr(parts[p][key], attr) for p in parts if p != "table_height"], axis=0)  # noqa: E731
    np.testing.assert_allclose(total(0, "translation_m"), base.translation_m)
    np.testing.assert_allclose(total(0, "rotation_deg"), base.rotation_deg)
    np.testing.assert_allclose(total(1, "translation_m"), scene.translation_m)
    np.testing.assert_allclose(total(1, "rotation_deg"), scene.rotation_deg)
    assert parts["table_height"][1].translation_m == [0.0, 0.0, -0.06]
    assert [layout_part(c) for c in LAYOUT_PART_CONDITIONS] == list(LAYOUT_PARTS)
    assert atoms("layout.table_tilt") == ("layout",) and layout_part("layout") is None


def test_the_table_height_alone_moves_the_table_top_and_nothing_else():
    import mujoco

    from dexbev.sim.benchmark import BenchmarkEnv

    with BenchmarkEnv("lift", "panda", image_size=(64, 64)) as env:
        table = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_BODY, "table")
        env.reset(21, "official", render=False)
        table0, base0 = env.data.xpos[table].copy(), env.robot.base_pose(env.model, env.data)
        env.reset(21, "layout.table_height", render=False)
        p = env.perturbation.to_dict()
        dz = p["scene"]["translation_m"][2]
        assert p["extra"]["layout_part"] == "table_height" and p["base"] == {
            "translation_m": [0.0] * 3,
            "rotation_deg": [0.0] * 3,
        }
        np.testing.assert_allclose(env.data.xpos[table], table0 + [0.0, 0.0, dz], atol=1e-9)
        np.testing.assert_allclose(env.robot.base_pose(env.model, env.data), base0, atol=1e-9)
        assert 0 < abs(dz) <= 0.10
