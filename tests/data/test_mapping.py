"""Joint and gripper names of real drivers mapped onto the robot models."""

import numpy as np
import pytest
from omegaconf import OmegaConf

from dexbev.data.sources.mapping import gripper_sources, joint_indices, joint_map, pick_entry
from dexbev.robots import load_robot

#: ur_robot_driver publishes /joint_states in alphabetical order, not the kinematic one.
UR_DRIVER = [
    "elbow_joint",
    "shoulder_lift_joint",
    "shoulder_pan_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]
UR_MAP = {f"robot0_{n}": n for n in UR_DRIVER}


def _source(**kw):
    return OmegaConf.create(kw)


def test_ur_driver_names_in_alphabetical_order_map_to_the_kinematic_order():
    robot = load_robot("ur5e")
    mapping = joint_map(_source(joint_map=UR_MAP), robot, "log.mcap")
    idx = joint_indices(UR_DRIVER, robot, mapping, "log.mcap")
    assert [UR_DRIVER[i] for i in idx] == [j.removeprefix("robot0_") for j in robot.joint_names]
    q_model = np.array([0.1, -1.2, 2.0, -0.5, 1.5, 0.3])  # kinematic order: pan, lift, elbow, wrist 1-3
    q_driver = np.empty(6)
    q_driver[idx] = q_model  # what the driver publishes, in its own order
    assert q_driver[UR_DRIVER.index("shoulder_pan_joint")] == 0.1 and q_driver[UR_DRIVER.index("elbow_joint")] == 2.0


def test_kinova_names():
    robot = load_robot("kinova3")
    names = [f"joint_{i}" for i in range(1, 8)]
    mapping = joint_map(_source(joint_map=dict(zip(robot.joint_names, names))), robot, "kinova")
    np.testing.assert_array_equal(joint_indices(names[::-1], robot, mapping, "kinova"), np.arange(7)[::-1])


def test_a_missing_joint_lists_both_name_sets():
    robot = load_robot("panda")
    mapping = joint_map(_source(), robot, "log.mcap")
    with pytest.raises(
        ValueError,
        match=r"log.mcap: the source has no joint for .*robot0_joint1 <- robot0_joint1.*"
        r"Model joints: \['robot0_joint1'.*source joints: \['panda_joint1'.*source.joint_map",
    ):
        joint_indices([f"panda_joint{i}" for i in range(1, 8)], robot, mapping, "log.mcap")


def test_a_mapping_of_an_unknown_model_joint_is_an_error():
    with pytest.raises(ValueError, match=r"joint_map maps \['joint1'\], which are not joints of the robot 'panda'"):
        joint_map(_source(joint_map={"joint1": "panda_joint1"}), load_robot("panda"), "cfg")


def test_two_model_joints_on_one_source_name_is_an_error():
    with pytest.raises(ValueError, match=r"same source name\(s\) \['panda_joint1'\]"):
        joint_map(
            _source(joint_map={"robot0_joint1": "panda_joint1", "robot0_joint2": "panda_joint1"}),
            load_robot("panda"),
            "cfg",
        )


def test_gripper_defaults_to_the_models_joint_through_the_map():
    robot = load_robot("panda")
    mapping = joint_map(_source(joint_map={"gripper0_right_finger_joint1": "panda_finger_joint1"}), robot, "cfg")
    (g,) = gripper_sources(_source(), robot, mapping, "cfg")
    assert (g.joint, g.open, g.closed) == ("panda_finger_joint1", 0.04, 0.0)
    value = pick_entry([0.5, 0.01, 0.3], ["panda_joint1", "panda_finger_joint1", "x"], g, 0, "cfg")
    assert g.normalise([value], "cfg")[0] == pytest.approx(0.75)


@pytest.mark.parametrize(
    "spec, raw, expected",
    [
        ({"topic": "/gripper", "open": 0.085, "closed": 0.0}, 0.0425, 0.5),  # a Robotiq finger gap in metres
        ({"topic": "/gripper"}, 0.25, 0.25),  # a normalised scalar
        ({"topic": "/gripper", "open": 255, "closed": 0}, 51, 0.8),  # a 0..255 command register
    ],
)
def test_gripper_units(spec, raw, expected):
    robot = load_robot("ur5e")
    (g,) = gripper_sources(_source(gripper=spec), robot, joint_map(_source(), robot, "cfg"), "cfg")
    assert g.normalise([pick_entry([raw], None, g, 0, "cfg")], "cfg")[0] == pytest.approx(expected)


def test_gripper_values_far_outside_the_range_are_an_error():
    robot = load_robot("ur5e")
    (g,) = gripper_sources(
        _source(gripper={"topic": "/gripper", "open": 0.085, "closed": 0.0}),
        robot,
        joint_map(_source(), robot, "cfg"),
        "cfg",
    )
    with pytest.raises(ValueError, match=r"ep frame 1: gripper value 85 .* far outside .*open=0.085 closed=0"):
        g.normalise([0.04, 85.0], "ep")  # millimetres where metres were configured


def test_a_two_arm_robot_needs_a_gripper_per_arm():
    robot = load_robot("panda_pair")
    with pytest.raises(ValueError, match="must be given per arm"):
        gripper_sources(_source(gripper={"topic": "/gripper"}), robot, joint_map(_source(), robot, "cfg"), "cfg")
    per_arm = {arm: {"feature": "observation.gripper", "index": i} for i, arm in enumerate(robot.arm_names)}
    gs = gripper_sources(_source(gripper=per_arm), robot, joint_map(_source(), robot, "cfg"), "cfg")
    assert [pick_entry([0.2, 0.9], None, g, k, "cfg") for k, g in enumerate(gs)] == [0.2, 0.9]


def test_equal_open_and_closed_values_are_an_error():
    robot = load_robot("panda")
    with pytest.raises(ValueError, match=r"open \(0.0\) and closed \(0.0\) must be finite and differ"):
        gripper_sources(
            _source(gripper={"topic": "/g", "open": 0, "closed": 0}), robot, joint_map(_source(), robot, "c"), "c"
        )


@pytest.mark.parametrize(
    "message, values, names",
    [
        (
            {"position": [0.02, 0.02], "name": ["finger_left", "finger_right"]},
            [0.02, 0.02],
            ["finger_left", "finger_right"],
        ),
        ({"width": 0.085}, 0.085, None),  # a JSON channel with one number
        ({"data": 128}, 128, None),
    ],
)
def test_gripper_messages_of_other_shapes(message, values, names):
    from types import SimpleNamespace

    from dexbev.data.sources.mcap_log import joint_vector

    assert joint_vector(message) == (values, names)
    assert joint_vector(SimpleNamespace(data=0.5)) == (0.5, None)  # std_msgs/Float64 as mcap-ros2 decodes it
    with pytest.raises(ValueError, match="needs one of position, values, value, data or width"):
        joint_vector({"effort": [1.0]})
