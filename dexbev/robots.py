"""The robot registry: ``conf/robot/<name>.yaml`` read into a ``Robot`` with MuJoCo forward kinematics.

A robot config names its model (robosuite robot + gripper classes, or an MJCF/URDF file), the body
its base frame sits on, and per arm: the joints, the TCP frame and the gripper's mapping to
``[0 open, 1 closed]``. ``Robot.fk`` runs MuJoCo's kinematics on that model; nothing here is
hand-written kinematics.

TCP convention (DESIGN.md §3): parallel-jaw grippers put the TCP between the jaw tips. Here it is a
site of the model (robosuite's ``grip_site``) plus a fixed offset in that site's frame: z points
out of the gripper along the approach direction, x along the line between the jaws.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np
from omegaconf import DictConfig, OmegaConf

from dexbev.config import conf_dir
from dexbev.geometry.se3 import invert_transform, make_transform
from dexbev.names import check_name


@dataclass(frozen=True)
class GripperSpec:
    """The joint that drives a gripper, and its values fully open and fully closed."""

    joint: str
    open: float
    closed: float

    def normalise(self, q) -> np.ndarray:
        """Joint value(s) -> gripper state in [0 open, 1 closed]."""
        return np.clip((np.asarray(q, dtype=np.float64) - self.open) / (self.closed - self.open), 0.0, 1.0)

    def joint_value(self, g) -> np.ndarray:
        """Gripper state in [0, 1] -> joint value."""
        return self.open + np.clip(np.asarray(g, dtype=np.float64), 0.0, 1.0) * (self.closed - self.open)


@dataclass(frozen=True)
class ArmSpec:
    name: str
    joints: tuple[str, ...]
    tcp_site: str
    tcp_offset: tuple[float, float, float]
    gripper: GripperSpec
    home: tuple[float, ...]

    @property
    def T_site_tcp(self) -> np.ndarray:
        return make_transform(t=self.tcp_offset)


@dataclass
class Robot:
    """A robot from the registry: its arms, and forward kinematics on its MuJoCo model."""

    name: str
    config: DictConfig
    arms: dict[str, ArmSpec]
    base_body: str
    T_body_base: np.ndarray  # the base frame in the base body's frame
    _fk_data: mujoco.MjData | None = field(default=None, repr=False)

    @property
    def arm_names(self) -> list[str]:
        return list(self.arms)

    @property
    def joint_names(self) -> list[str]:
        """All arm joints, arm by arm in config order: the layout of ``fk``'s input."""
        return [j for arm in self.arms.values() for j in arm.joints]

    @property
    def home(self) -> np.ndarray:
        return np.concatenate([np.asarray(arm.home, dtype=np.float64) for arm in self.arms.values()])

    @cached_property
    def model(self) -> mujoco.MjModel:
        """The robot alone (no scene), compiled by MuJoCo from its configured model."""
        model = build_model(self.config.model)
        missing = [j for j in self.joint_names if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) < 0]
        missing += [
            a.tcp_site for a in self.arms.values() if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, a.tcp_site) < 0
        ]
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.base_body) < 0:
            missing.append(self.base_body)
        if missing:
            raise ValueError(f"robot '{self.name}' (conf/robot/{self.name}.yaml): names not in its model: {missing}")
        return model

    def fk(self, joint_positions) -> dict[str, np.ndarray]:
        """Per-arm ``T_base_tcp`` (4x4, or (T, 4, 4) for a (T, n) batch) from arm joint positions.

        ``joint_positions`` is laid out as ``joint_names`` (arm by arm), or a dict arm -> joints.
        """
        q = self._flatten(joint_positions)
        single = q.ndim == 1
        q = np.atleast_2d(q)
        model = self.model
        data = self._fk_data or mujoco.MjData(model)
        self._fk_data = data
        qadr = np.array(
            [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in self.joint_names]
        )
        out = {arm: np.empty((len(q), 4, 4)) for arm in self.arms}
        for t, q_t in enumerate(q):
            data.qpos[:] = model.qpos0
            data.qpos[qadr] = q_t
            mujoco.mj_kinematics(model, data)
            for arm, T in self.tcp_poses(model, data).items():
                out[arm][t] = T
        return {arm: T[0] for arm, T in out.items()} if single else out

    def tcp_poses(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """Per-arm ``T_base_tcp`` read off any MuJoCo model that contains this robot (after kinematics)."""
        T_world_base = body_pose(model, data, self.base_body) @ self.T_body_base
        T_base_world = invert_transform(T_world_base)
        return {
            arm: T_base_world @ site_pose(model, data, spec.tcp_site) @ spec.T_site_tcp
            for arm, spec in self.arms.items()
        }

    def base_pose(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """``T_world_base`` in a model that contains this robot."""
        return body_pose(model, data, self.base_body) @ self.T_body_base

    def gripper_state(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        """Per-arm gripper state in [0 open, 1 closed] from the gripper joints of a live model."""
        out = {}
        for arm, spec in self.arms.items():
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, spec.gripper.joint)
            out[arm] = float(spec.gripper.normalise(data.qpos[model.jnt_qposadr[j]]))
        return out

    def _flatten(self, joint_positions) -> np.ndarray:
        if isinstance(joint_positions, dict):
            unknown = set(joint_positions) - set(self.arms)
            if unknown:
                raise ValueError(f"robot '{self.name}': unknown arms {sorted(unknown)}; it has {self.arm_names}")
            joint_positions = np.concatenate([np.atleast_1d(joint_positions[a]) for a in self.arms], axis=-1)
        q = np.asarray(joint_positions, dtype=np.float64)
        if q.shape[-1] != len(self.joint_names) or q.ndim > 2:
            raise ValueError(
                f"robot '{self.name}': expected {len(self.joint_names)} joint positions ({self.joint_names}), "
                f"got shape {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            raise ValueError(f"robot '{self.name}': joint positions contain NaN or inf")
        return q


def body_pose(model, data, body: str) -> np.ndarray:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if i < 0:
        raise ValueError(f"body {body!r} is not in the model")
    return make_transform(data.xmat[i].reshape(3, 3), data.xpos[i])


def site_pose(model, data, site: str) -> np.ndarray:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if i < 0:
        raise ValueError(f"site {site!r} is not in the model")
    return make_transform(data.site_xmat[i].reshape(3, 3), data.site_xpos[i])


def build_model(cfg: DictConfig) -> mujoco.MjModel:
    """Compile a robot model: ``source: robosuite`` (robot + gripper classes) or ``source: file`` (MJCF/URDF)."""
    if cfg.source == "file":
        return mujoco.MjModel.from_xml_path(str(Path(cfg.path).expanduser()))
    if cfg.source != "robosuite":
        raise ValueError(f"robot model source must be 'robosuite' or 'file', got {cfg.source!r}")
    import robosuite.models.robots as robots
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.world import MujocoWorldBase

    world = MujocoWorldBase()
    for idn, spec in enumerate(cfg.robots):
        robot = getattr(robots, spec.robot)(idn=idn)
        grippers = spec.get("grippers") or dict.fromkeys(robot.arms, spec.gripper)
        for arm, gripper in grippers.items():
            robot.add_gripper(gripper_factory(gripper, idn=f"{idn}_{arm}"), robot.eef_name[arm])
        robot.set_base_xpos(list(spec.get("pos", [0.0, 0.0, 0.0])))
        robot.set_base_ori([0.0, 0.0, float(np.deg2rad(spec.get("yaw_deg", 0.0)))])
        world.merge(robot)
    return world.get_model(mode="mujoco")


def robot_names() -> list[str]:
    return sorted(p.stem for p in (conf_dir() / "robot").glob("*.yaml"))


def load_robot(name: str) -> Robot:
    """Read ``conf/robot/<name>.yaml``; errors name the file and the missing or bad key."""
    check_name(name, "robot")
    path = conf_dir() / "robot" / f"{name}.yaml"
    if not path.exists():
        raise ValueError(f"unknown robot {name!r}: {path} does not exist; known robots: {robot_names()}")
    return robot_from_config(OmegaConf.load(path), str(path))


def robot_from_config(cfg: DictConfig, path: str = "robot config") -> Robot:
    """A ``Robot`` from a robot config already loaded (e.g. composed into a dataset config)."""
    name = check_name(str(cfg.get("name")), "robot")
    try:
        arms = {
            arm: ArmSpec(
                name=arm,
                joints=tuple(spec.joints),
                tcp_site=spec.tcp.site,
                tcp_offset=tuple(float(x) for x in spec.tcp.get("offset", (0.0, 0.0, 0.0))),
                gripper=GripperSpec(spec.gripper.joint, float(spec.gripper.open), float(spec.gripper.closed)),
                home=tuple(float(x) for x in spec.home),
            )
            for arm, spec in cfg.arms.items()
        }
        base = cfg.base
        robot = Robot(name, cfg, arms, base.body, make_transform(t=base.get("offset", (0.0, 0.0, 0.0))))
    except Exception as err:  # omegaconf raises on missing keys; say which file
        raise ValueError(f"{path}: bad robot config: {err}") from err
    for arm in arms.values():
        if len(arm.home) != len(arm.joints):
            raise ValueError(f"{path}: arm '{arm.name}' has {len(arm.joints)} joints but {len(arm.home)} home values")
        if arm.gripper.open == arm.gripper.closed:
            raise ValueError(f"{path}: arm '{arm.name}' gripper open and closed values are equal")
    if len(arms) > 2:
        raise ValueError(f"{path}: at most two arms (the action layout has two arm slots), got {list(arms)}")
    return robot


def main(argv=None) -> int:
    """``python -m dexbev.robots [name ...]``: validate robot configs and print each arm's home TCP."""
    import sys

    names = (sys.argv[1:] if argv is None else argv) or robot_names()
    for name in names:
        robot = load_robot(name)
        tcp = robot.fk(robot.home)
        print(f"{name}: {len(robot.joint_names)} joints, base body {robot.base_body}")
        for arm, spec in robot.arms.items():
            p = tcp[arm][:3, 3]
            print(
                f"  {arm}: {len(spec.joints)} joints, TCP at home [{p[0]:+.3f} {p[1]:+.3f} {p[2]:+.3f}] m "
                f"in the base frame, "
                f"gripper {spec.gripper.joint} open={spec.gripper.open:g} closed={spec.gripper.closed:g}"
            )
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
