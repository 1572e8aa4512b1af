"""Data that reads but cannot be right (issue 21 §6): each is an error that names where and says which flag
turns it off, on the session's real sim store and the real robot models."""

import json

import numpy as np
import pytest
from omegaconf import OmegaConf

from dexbev.align.stage import tcp_in_bev
from dexbev.data.plausibility import ImplausibleData, check_gripper_direction, check_settings
from dexbev.data.sources.mapping import gripper_sources, joint_map
from dexbev.robots import load_robot
from tests.data.test_bad_input import _copy_source, _episode, _lerobot_mapping

NO_CHECKS = {"tcp_reach": False, "tcp_below_base_m": None, "ee_within_m": None}


@pytest.fixture(scope="module")
def raw_episode(sim_storage):
    _, out = sim_storage
    return out["raw"].read(0)


def _swapped(ep, a: int, b: int) -> np.ndarray:
    q = ep.joint_positions.copy()
    q[:, [a, b]] = q[:, [b, a]]
    return q


def test_the_sim_demos_pass_every_check(raw_episode):
    robot = load_robot("panda")
    _, report = tcp_in_bev(robot, raw_episode, np.eye(4), check_settings(None), "sim episode 0")
    assert report["position_max_m"] < 0.005  # the EE field agrees with FK


@pytest.mark.parametrize("with_ee_field", [True, False])
def test_a_joint_map_that_swaps_joints_2_and_4_is_an_error(raw_episode, with_ee_field):
    """The FK TCP of the swapped joints leaves the arm's workspace; found from the joints alone too."""
    import dataclasses

    robot = load_robot("panda")
    ep = dataclasses.replace(
        raw_episode,
        joint_positions=_swapped(raw_episode, 1, 3),
        tcp_pose=raw_episode.tcp_pose if with_ee_field else None,
    )
    settings = {**check_settings(None), "ee_within_m": None}  # the FK check alone
    with pytest.raises(
        ImplausibleData, match=r"sim episode 0 frame \d+: the FK TCP of arm 'right' is .* (below its base|beyond)"
    ):
        tcp_in_bev(robot, ep, np.eye(4), settings, "sim episode 0")
    tcp_in_bev(robot, ep, np.eye(4), {**check_settings(None), **NO_CHECKS}, "sim episode 0")  # the flags turn it off


def test_an_ee_field_far_from_fk_is_an_error(raw_episode):
    import dataclasses

    robot = load_robot("panda")
    tcp = raw_episode.tcp_pose.copy()
    tcp[5:, 0, 0] += 1.7  # 1.7 m off from frame 5 on
    ep = dataclasses.replace(raw_episode, tcp_pose=tcp)
    with pytest.raises(ImplausibleData, match=r"frame 5: the dataset's EE field is 1.700 m from the FK TCP"):
        tcp_in_bev(robot, ep, np.eye(4), check_settings(None), "sim episode 0")
    _, report = tcp_in_bev(robot, ep, np.eye(4), {**check_settings(None), "ee_within_m": None}, "sim episode 0")
    assert report["position_max_m"] == pytest.approx(1.7, abs=0.01)  # off: still recorded in provenance


@pytest.mark.parametrize("robot_name", ["panda", "ur5e"])
def test_open_and_closed_swapped_on_the_models_own_gripper_joint(robot_name):
    """MCAP and LeRobot sources build their gripper mapping with the same function; a swapped one on the model's
    own gripper joint contradicts the model's range."""
    robot = load_robot(robot_name)
    spec = robot.arms["right"].gripper
    for source in ({}, {"joint_map": {spec.joint: "driver_finger_joint"}}):
        mapping = joint_map(OmegaConf.create(source), robot, "log.mcap")
        swapped = {**source, "gripper": {"joint": mapping[spec.joint], "open": spec.closed, "closed": spec.open}}
        grippers = gripper_sources(OmegaConf.create(swapped), robot, mapping, "log.mcap")
        with pytest.raises(ImplausibleData, match=r"log.mcap: .* open and closed are swapped"):
            check_gripper_direction(grippers, robot, mapping, "log.mcap", check_settings(None))
        check_gripper_direction(
            grippers, robot, mapping, "log.mcap", {**check_settings(None), "gripper_direction": False}
        )
        right = {**source, "gripper": {"joint": mapping[spec.joint], "open": spec.open, "closed": spec.closed}}
        ok = gripper_sources(OmegaConf.create(right), robot, mapping, "log.mcap")
        check_gripper_direction(ok, robot, mapping, "log.mcap", check_settings(None))


def test_a_lerobot_fps_that_disagrees_with_the_timestamps_is_an_error(sim_storage, sim_cfg, tmp_path):
    from dexbev.config import replace_sections
    from dexbev.data.ingest import ingest

    root = _copy_source(sim_storage, tmp_path)
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    spacing = 1.0 / info["fps"]
    info["fps"] = 30 if abs(info["fps"] - 30) > 3 else 10  # the timestamps stay 1/fps apart
    info_path.write_text(json.dumps(info, indent=2))
    cfg = replace_sections(sim_cfg, source=_lerobot_mapping(root))
    with pytest.raises(
        ImplausibleData,
        match=rf"episode 0: the source declares {info['fps']} fps, but its timestamps "
        rf"are {spacing:.4g} s apart",
    ):
        ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    assert not (tmp_path / "raw" / "info.json").exists()  # nothing committed


def test_a_nan_intrinsic_in_one_frame_is_named():
    ep = _episode(n=6)
    ep.cameras["front"].K[4, 0, 0] = np.nan
    with pytest.raises(ValueError, match=r"frame 4.* camera 'front' K"):
        ep.validate("data.parquet")


@pytest.mark.parametrize("value", [3.5, "three", None, 0, True])
def test_a_non_integer_episode_count_names_the_key(value, tmp_path):
    from dexbev.data.sources.sim import generator_config

    source = OmegaConf.create({"type": "sim", "task": "lift", "n_episodes": value})
    with pytest.raises(ValueError, match=r"dataset 'x': source.n_episodes must be a whole number >= 1"):
        generator_config(source, "panda", tmp_path, "x")


def test_unknown_check_keys_are_named():
    with pytest.raises(ValueError, match=r"checks has unknown keys \['tcp_raech'\]"):
        check_settings(OmegaConf.create({"name": "d", "checks": {"tcp_raech": False}}))
