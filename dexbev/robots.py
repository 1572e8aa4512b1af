"""The robot registry: ``conf/robot/<name>.yaml`` read into a ``Robot`` with MuJoCo forward kinematics.

A robot config names its model (robosuite robot + gripper classes, or an MJCF/URDF file), the body
its base frame sits on, and per arm: the joints, the TCP frame and the gripper's mapping to
``[0 open, 1 closed]``. ``Robot.fk`` runs MuJoCo's kinematics on that model; nothing here is
hand-written kinematics.

TCP convention (docs/design.md#conventions): parallel-jaw grippers put the TCP between the jaw tips. Here it is a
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
from dexbev.geometry.mesh import decimate, move_parts
from dexbev.geometry.se3 import invert_transform, make_transform
from dexbev.names import check_name


@dataclass(frozen=True)
class GripperSpec:
    """The joint that drives a gripper, its values fully open and fully closed, and the joints of its linkage
    that follow it (``coupled``: joint -> (ratio, offset), ``q = ratio * q_driver + offset``), which only the
    robot's surface (``Robot.surface``) needs."""

    joint: str
    open: float
    closed: float
    coupled: tuple[tuple[str, float, float], ...] = ()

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

    @cached_property
    def reach(self) -> dict[str, float]:
        """Per arm, the farthest its TCP gets from the base (m), over 2000 joint configurations drawn within the
        model's limits (unlimited joints over a full turn)."""
        model, lo, hi = self.model, [], []
        for j in self.joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            limited = bool(model.jnt_limited[jid])
            lo.append(model.jnt_range[jid, 0] if limited else -np.pi)
            hi.append(model.jnt_range[jid, 1] if limited else np.pi)
        q = np.random.default_rng(0).uniform(lo, hi, size=(2000, len(lo)))
        return {arm: float(np.linalg.norm(T[:, :3, 3], axis=-1).max()) for arm, T in self.fk(q).items()}

    @cached_property
    def _surface_mesh(self) -> tuple[np.ndarray, np.ndarray, list[tuple[int, slice]]]:
        """The visual surface in the geoms' own frames: vertices (V, 3), faces (F, 3) and each geom's slice of
        the vertices. Every visible geom (alpha > 0) counts: robosuite's collision hulls are drawn as well as
        its visual meshes, so a camera sees both. Meshes are decimated to ``SURFACE_FACE_RATIO`` of their faces (at
        least ``SURFACE_MIN_FACES``)."""
        m = self.model
        vertices, faces, parts, n = [], [], [], 0
        for g in range(m.ngeom):
            mesh = geom_mesh(m, g) if m.geom_rgba[g, 3] > 0 else None
            if mesh is None:
                continue
            v, f = decimate(*mesh, max(SURFACE_MIN_FACES, int(SURFACE_FACE_RATIO * len(mesh[1]))))
            vertices.append(v)
            faces.append(f + n)
            parts.append((g, slice(n, n + len(v))))
            n += len(v)
        if not parts:
            return np.zeros((0, 3)), np.zeros((0, 3), np.int64), []
        return np.concatenate(vertices), np.concatenate(faces), parts

    def surface(self, joint_positions, gripper) -> tuple[np.ndarray, np.ndarray]:
        """The robot's visual surface in its base frame at one joint state, as a mesh (vertices (V, 3), faces
        (F, 3)): the arm joints (``joint_names`` order) and each arm's gripper state in [0, 1] (``gripper``, arm
        order, or a dict arm -> state), its linkage set through ``GripperSpec.coupled``."""
        q = self._flatten(joint_positions)
        if q.ndim != 1:
            raise ValueError(f"robot '{self.name}': surface() takes one joint state, got shape {q.shape}")
        g = np.atleast_1d(
            np.asarray([gripper[a] for a in self.arms] if isinstance(gripper, dict) else gripper, np.float64)
        )
        if g.shape != (len(self.arms),) or not np.all(np.isfinite(g)):
            raise ValueError(f"robot '{self.name}': expected {len(self.arms)} finite gripper states, got {g}")
        m = self.model
        data = self._fk_data or mujoco.MjData(m)
        self._fk_data = data
        data.qpos[:] = m.qpos0
        data.qpos[self._qpos_adr(self.joint_names)] = q
        for spec, state in zip(self.arms.values(), g):
            driver = float(spec.gripper.joint_value(state))
            data.qpos[self._qpos_adr([spec.gripper.joint])] = driver
            for joint, ratio, offset in spec.gripper.coupled:
                data.qpos[self._qpos_adr([joint])] = ratio * driver + offset
        mujoco.mj_kinematics(m, data)
        T_base_world = invert_transform(self.base_pose(m, data))
        local, faces, parts = self._surface_mesh
        geoms = [geom for geom, _ in parts]
        T_world_geoms = np.zeros((len(parts), 4, 4))
        T_world_geoms[:, :3, :3] = data.geom_xmat[geoms].reshape(-1, 3, 3)
        T_world_geoms[:, :3, 3] = data.geom_xpos[geoms]
        T_world_geoms[:, 3, 3] = 1.0
        starts = [rows.start for _, rows in parts] + [len(local)]
        T_base_geoms = T_base_world @ T_world_geoms
        return move_parts(local, np.asarray(starts), T_base_geoms), faces

    def _qpos_adr(self, joints) -> np.ndarray:
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
        if min(ids) < 0:
            raise ValueError(
                f"robot '{self.name}': joints {[j for j, i in zip(joints, ids) if i < 0]} not in its model"
            )
        return self.model.jnt_qposadr[ids]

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


#: How far the robot's surface is decimated (``decimate``): a tenth of each mesh's faces, never below 400 (a
#: gripper's finger keeps its shape). Against the 4 mm vertex clustering before it (cache format 4), the robot's
#: masks find the same share of MuJoCo's robot pixels and the robot layer's top stays within its 3x3 neighbours'
#: range to 4.3 mm (p99), at a third of the faces (docs/performance.md).
SURFACE_FACE_RATIO = 0.1
SURFACE_MIN_FACES = 400


def geom_mesh(model: mujoco.MjModel, geom: int, segments: int = 12) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (V, 3), faces (F, 3)) of one geom in its own frame: a mesh's, or a box, sphere, ellipsoid,
    cylinder or capsule tessellated with ``segments`` around its axis; None for planes and height fields."""
    kind, size = int(model.geom_type[geom]), model.geom_size[geom]
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        return model.mesh_vert[v0 : v0 + nv].astype(np.float64), model.mesh_face[f0 : f0 + nf].astype(np.int64)
    if kind == G.mjGEOM_BOX:
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64) * size
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        return corners, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], np.int64)
    if kind not in (G.mjGEOM_SPHERE, G.mjGEOM_ELLIPSOID, G.mjGEOM_CYLINDER, G.mjGEOM_CAPSULE):
        return None
    # A surface of revolution about z: rings of (radius, z) profile points, joined by quads.
    angle = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    if kind == G.mjGEOM_CYLINDER:
        profile = [(0.0, -size[1]), (size[0], -size[1]), (size[0], size[1]), (0.0, size[1])]
    else:
        polar = np.linspace(-np.pi / 2, np.pi / 2, segments // 2 + 1)
        lift = size[1] if kind == G.mjGEOM_CAPSULE else 0.0
        profile = [(size[0] * np.cos(a), size[0] * np.sin(a) + np.sign(a) * lift) for a in polar]
    rings = np.array([[[r * np.cos(a), r * np.sin(a), z] for a in angle] for r, z in profile])
    if kind == G.mjGEOM_ELLIPSOID:
        rings = rings * (size / size[0])
    faces = []
    for i in range(len(rings) - 1):
        for k in range(segments):
            a, b = i * segments + k, i * segments + (k + 1) % segments
            c, d = b + segments, a + segments
            faces += [(a, b, c), (a, c, d)]
    return rings.reshape(-1, 3), np.array(faces, np.int64)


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


def _check_model_section(model, path: str) -> None:
    """The ``model`` section's shape, read when the config loads, not when a stage first builds the model."""
    source = model.get("source") if hasattr(model, "get") else None
    needs = {"robosuite": "robots", "file": "path"}
    if source not in needs or not model.get(needs[source]):
        raise ValueError(
            f"{path}: the robot config needs a `model` section, {{source: robosuite, robots: [{{robot: Panda, "
            f"gripper: PandaGripper}}]}} or {{source: file, path: robot.xml}}; got {model!r}"
        )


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
    name = check_name(cfg.get("name"), "robot", f"{path}: name")
    _check_model_section(cfg.get("model"), path)
    try:
        arms = {
            arm: ArmSpec(
                name=arm,
                joints=tuple(spec.joints),
                tcp_site=spec.tcp.site,
                tcp_offset=tuple(float(x) for x in spec.tcp.get("offset", (0.0, 0.0, 0.0))),
                gripper=GripperSpec(
                    spec.gripper.joint,
                    float(spec.gripper.open),
                    float(spec.gripper.closed),
                    tuple((j, float(r), float(o)) for j, (r, o) in (spec.gripper.get("coupled") or {}).items()),
                ),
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
