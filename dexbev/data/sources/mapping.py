"""Names and units of a lab's driver mapped onto the robot model: joints and grippers, for every source.

Real drivers publish their own joint names (``panda_joint1`` from franka_ros, ``shoulder_pan_joint``
from ur_robot_driver, ``joint_1`` from kinova), often in another order, and the gripper on a topic of
its own as a finger width in metres or a normalised scalar. The dataset config says how they map:

    source:
      joint_map:                       # model joint <- source name; unmapped model joints keep their own name
        robot0_joint1: panda_joint1
        ...
      gripper:                         # one mapping per arm ({<arm>: {...}}); a single-arm robot may omit the arm
        joint: panda_finger_joint1     # a joint of the joint stream (MCAP joint_states, the LeRobot state's names)
        topic: null                    # MCAP: a topic of its own (JointState, std_msgs/Float64, or JSON)
        feature: null                  # LeRobot: a feature of its own
        index: null                    # the entry of a vector topic / feature (default: the arm's position)
        open: 0.04                     # the source's value fully open ...
        closed: 0.0                    # ... and fully closed (default: the model's gripper joint range, or 0 / 1)

Without a ``gripper`` mapping, each arm's gripper is the model's gripper joint (through ``joint_map``)
with the model's open / closed values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexbev.names import check_name

#: Keys of one arm's gripper mapping.
GRIPPER_KEYS = frozenset({"joint", "topic", "feature", "index", "open", "closed"})


#: A LeRobot camera mapping's keys whose values are feature keys (lerobot reads ``videos/<key>/...`` by them).
FEATURE_KEYS = ("rgb", "depth", "K", "T_world_cam")


def check_camera_mapping(cameras: dict, where: str, lerobot: bool = False) -> None:
    """A source's camera mapping (``source.cameras``): each camera name, and for a LeRobot source each feature key,
    becomes part of a path (the BEV cache's ``<camera>.rgb.npy``, lerobot's video folders), so each must pass
    ``dexbev.names.check_name``; the error names the key."""
    for cam, spec in (cameras or {}).items():
        check_name(cam, "camera", f"{where}: source.cameras")
        if lerobot and isinstance(spec, dict):
            for key in FEATURE_KEYS:
                if spec.get(key) is not None:
                    check_name(spec[key], "LeRobot feature key", f"{where}: source.cameras.{cam}.{key}")


def joint_map(source_cfg, robot, where: str) -> dict[str, str]:
    """Model joint -> source name for every joint the dataset reads (arm joints and gripper joints)."""
    given = dict(source_cfg.get("joint_map") or {})
    model = set(robot.joint_names) | {arm.gripper.joint for arm in robot.arms.values()}
    unknown = sorted(set(given) - model)
    if unknown:
        raise ValueError(
            f"{where}: joint_map maps {unknown}, which are not joints of the robot '{robot.name}' "
            f"model (its joints: {sorted(model)})"
        )
    targets = list(given.values())
    twice = sorted({t for t in targets if targets.count(t) > 1})
    if twice:
        raise ValueError(f"{where}: joint_map maps several model joints to the same source name(s) {twice}")
    return {j: str(given.get(j, j)) for j in sorted(model)}


def joint_indices(source_names, robot, mapping: dict[str, str], where: str) -> np.ndarray:
    """Indices into ``source_names`` of the robot's arm joints, in the model's order (``robot.joint_names``).

    A model joint whose source name is absent is an error that lists both name sets.
    """
    names = [str(n) for n in source_names]
    missing = [j for j in robot.joint_names if mapping[j] not in names]
    if missing:
        shown = ", ".join(f"{j} <- {mapping[j]}" for j in missing)
        raise ValueError(
            f"{where}: the source has no joint for the robot '{robot.name}' model joints [{shown}]. "
            f"Model joints: {robot.joint_names}; source joints: {names}. "
            "Map them in the dataset config: source.joint_map: {<model joint>: <source name>}"
        )
    return np.array([names.index(mapping[j]) for j in robot.joint_names], int)


@dataclass(frozen=True)
class GripperSource:
    """Where one arm's gripper value comes from in the source, and its open / closed values there."""

    arm: str
    joint: str | None
    topic: str | None
    feature: str | None
    index: int | None
    open: float
    closed: float

    def normalise(self, values, where: str) -> np.ndarray:
        """Source values -> gripper state in [0 open, 1 closed]; values far outside the range are an error."""
        v = np.asarray(values, np.float64)
        if not np.all(np.isfinite(v)):
            f = int(np.flatnonzero(~np.isfinite(v))[0])
            raise ValueError(f"{where} frame {f}: gripper value {v[f]!r} of arm '{self.arm}' is not finite")
        g = (v - self.open) / (self.closed - self.open)
        bad = np.flatnonzero((g < -0.5) | (g > 1.5))
        if len(bad):
            f = int(bad[0])
            raise ValueError(
                f"{where} frame {f}: gripper value {v[f]:.6g} of arm '{self.arm}' is far outside its configured range "
                f"open={self.open:g} closed={self.closed:g}; check source.gripper (units: metres of finger width, "
                "a normalised scalar, or the joint's own value?)"
            )
        return np.clip(g, 0.0, 1.0)


def gripper_sources(source_cfg, robot, mapping: dict[str, str], where: str) -> list[GripperSource]:
    """One ``GripperSource`` per arm, in the robot's arm order."""
    cfg = source_cfg.get("gripper")
    cfg = {} if cfg is None else dict(cfg)
    if cfg and set(cfg) <= GRIPPER_KEYS:  # the single-arm shorthand
        if len(robot.arms) != 1:
            raise ValueError(
                f"{where}: source.gripper must be given per arm ({robot.arm_names}) for a robot with "
                f"{len(robot.arms)} arms"
            )
        cfg = {robot.arm_names[0]: cfg}
    unknown = sorted(set(cfg) - set(robot.arm_names))
    if unknown:
        raise ValueError(
            f"{where}: source.gripper names {unknown}, which are neither arms of '{robot.name}' "
            f"({robot.arm_names}) nor gripper keys ({sorted(GRIPPER_KEYS)})"
        )
    out = []
    for arm, spec in robot.arms.items():
        given = dict(cfg.get(arm) or {})
        bad_keys = sorted(set(given) - GRIPPER_KEYS)
        if bad_keys:
            raise ValueError(
                f"{where}: source.gripper.{arm} has unknown keys {bad_keys} (known: {sorted(GRIPPER_KEYS)})"
            )
        kinds = [k for k in ("topic", "feature") if given.get(k)]
        if len(kinds) > 1:
            raise ValueError(f"{where}: source.gripper.{arm} sets both topic and feature; choose one")
        joint = given.get("joint")
        if not kinds and not joint:
            joint = mapping[spec.gripper.joint]
        model_joint = not kinds and joint == mapping[spec.gripper.joint]
        default_open, default_closed = (spec.gripper.open, spec.gripper.closed) if model_joint else (0.0, 1.0)
        try:
            lo = float(given.get("open", default_open))
            hi = float(given.get("closed", default_closed))
        except (TypeError, ValueError) as err:
            raise ValueError(f"{where}: source.gripper.{arm}.open / closed must be numbers ({err})") from None
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo == hi:
            raise ValueError(f"{where}: source.gripper.{arm}: open ({lo}) and closed ({hi}) must be finite and differ")
        index = given.get("index")
        out.append(
            GripperSource(
                arm,
                None if not joint else str(joint),
                given.get("topic"),
                given.get("feature"),
                None if index is None else int(index),
                lo,
                hi,
            )
        )
    return out


def pick_entry(values, names, gripper: GripperSource, position: int, where: str) -> float:
    """One gripper value out of a vector message / feature: by joint name, by index, or by the arm's position."""
    values = np.atleast_1d(np.asarray(values, np.float64))
    if gripper.joint and names:
        names = [str(n) for n in names]
        if gripper.joint not in names:
            raise ValueError(
                f"{where}: no gripper joint {gripper.joint!r} for arm '{gripper.arm}' "
                f"(the source has {names}); set source.gripper.joint"
            )
        return float(values[names.index(gripper.joint)])
    k = gripper.index if gripper.index is not None else (position if len(values) > 1 else 0)
    if not 0 <= k < len(values):
        raise ValueError(f"{where}: gripper index {k} of arm '{gripper.arm}' is outside the {len(values)} values")
    return float(values[k])
