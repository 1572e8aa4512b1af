"""The simulated benchmark: robosuite tasks with the paper's perturbation conditions, seeded and recorded.

``BenchmarkEnv(task, robot)`` wraps a robosuite 1.5.1 environment (OSC end-effector control, soft
resets only: robosuite's ``hard_reset`` would rebuild the model and undo the mutations, so every
mutation is re-applied from the canonical values after each reset). Observations are rendered by
our own MuJoCo renderer in the OpenCV convention with metric depth, so they carry everything a
policy needs: images, depth, ``K`` and ``T_world_cam`` per camera, joint positions, per-arm TCP
poses and gripper states, and the instruction. ``observation["privileged"]`` holds the simulator's
object state for scripted experts only.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import mujoco
import numpy as np
from omegaconf import OmegaConf
from scipy.spatial.transform import Rotation

from dexbev.config import conf_dir
from dexbev.geometry.camera import aligned_vertex_map
from dexbev.geometry.se3 import invert_transform, make_transform
from dexbev.names import check_name
from dexbev.robots import Robot, load_robot, site_pose
from dexbev.sim.cameras import R_GL_CV, RgbdRenderer, camera_from_mujoco, camera_id
from dexbev.sim.osc_stepper import OscStepper
from dexbev.sim.perturbation import (
    Perturbation,
    check_condition,
    mutated_camera_pose,
    points_in_roi,
    sample_camera_mutation,
    sample_rigid_mutation,
)


def load_benchmark(task: str):
    check_name(task, "task")
    path = conf_dir() / "benchmark" / f"{task}.yaml"
    if not path.exists():
        known = sorted(p.stem for p in (conf_dir() / "benchmark").glob("*.yaml"))
        raise ValueError(f"unknown task {task!r}: {path} does not exist; known tasks: {known}")
    return OmegaConf.load(path)


def _quiet_robosuite():
    import logging

    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)


class BenchmarkEnv:
    """One task x robot of the benchmark; ``reset(seed, condition)`` samples and applies a perturbation."""

    def __init__(self, task: str, robot: str, image_size: tuple[int, int] | None = None, osc_stepper: bool = True):
        _quiet_robosuite()
        import robosuite

        self.spec = load_benchmark(task)
        if robot not in self.spec.robots:
            raise ValueError(f"task {task!r} runs with robots {list(self.spec.robots)}, not {robot!r}")
        self.task = task
        self.robot: Robot = load_robot(robot)
        self.image_size = tuple(image_size or self.spec.image_size)
        # robosuite draws some model parameters (e.g. Lift's cube size) from numpy's global RNG
        # while building the model: fix it, so every BenchmarkEnv of a task is the same model.
        np.random.seed(0)
        self.env = robosuite.make(
            self.spec.env,
            robots=[r.robot for r in self.robot.config.model.robots],
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
            use_object_obs=True,
            horizon=self.spec.horizon,
            control_freq=self.spec.control_freq,
            hard_reset=False,
            ignore_done=True,
            **(OmegaConf.to_container(self.spec.env_kwargs) if "env_kwargs" in self.spec else {}),
        )
        self.model, self.data = self.env.sim.model._model, self.env.sim.data._data
        # Our arm name for each robosuite robot (robot0, robot1, ...), from the joint name prefixes.
        self.arm_order = [
            next(arm for arm, spec in self.robot.arms.items() if spec.joints[0].startswith(f"robot{i}_"))
            for i in range(len(self.env.robots))
        ]
        self.cameras = [self.spec.third_person, *self.spec.wrist]
        self._renderer = RgbdRenderer(self.model, self.image_size[1], self.image_size[0])
        vis_h, vis_w = self.spec.visibility.render_size
        self._vis_renderer = RgbdRenderer(self.model, vis_w, vis_h)
        self._canonical = self._read_canonical()
        self.perturbation: Perturbation | None = None
        # robosuite's own step where OscStepper cannot reproduce it (dexbev/sim/osc_stepper.py)
        self.use_osc_stepper = bool(osc_stepper) and OscStepper.unsupported(self.env) is None
        self._stepper: OscStepper | None = None
        self._success_streak = 0
        self.steps = 0

    # -- canonical values, read once, restored before every reset ---------------------------------
    def _root_bodies(self) -> list[int]:
        bodies = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, r.robot_model.root_body) for r in self.env.robots]
        if any(self.model.body_parentid[b] != 0 for b in bodies):
            raise RuntimeError(f"{self.task}: robot root bodies must be children of the world to be moved")
        return bodies

    def _read_canonical(self) -> dict:
        m = self.model
        cam = camera_id(m, self.spec.third_person)
        table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "table")
        roots = self._root_bodies()
        return {
            "cam": (cam, m.cam_pos[cam].copy(), m.cam_quat[cam].copy()),
            "table": (table, m.body_pos[table].copy(), m.body_quat[table].copy()),
            "roots": [(b, m.body_pos[b].copy(), m.body_quat[b].copy()) for b in roots],
            "table_offset": np.array(self.env.table_offset, dtype=np.float64).copy(),
        }

    def _restore_canonical(self):
        c, m = self._canonical, self.model
        cam, pos, quat = c["cam"]
        m.cam_pos[cam], m.cam_quat[cam] = pos, quat
        for body, pos, quat in [c["table"], *c["roots"]]:
            m.body_pos[body], m.body_quat[body] = pos, quat
        self._set_table_offset(c["table_offset"])

    def _set_table_offset(self, offset):
        # robosuite's success checks read the table height from these (plain Python) attributes.
        self.env.table_offset = np.array(offset)
        self.env.model.mujoco_arena.table_offset = np.array(offset)

    # -- episodes ---------------------------------------------------------------------------------
    def reset(self, seed: int, condition: str = "official", render: bool = True) -> dict:
        check_condition(condition)
        rng = np.random.default_rng(seed)
        np.random.seed(seed % (2**32))  # robosuite's object placement draws from numpy's global RNG
        self._restore_canonical()
        self.env.reset()
        perturbation = Perturbation(condition=condition, seed=seed)
        if "layout" in condition:
            self._apply_layout(rng, perturbation)
        if "camera" in condition:
            self._apply_camera(rng, perturbation)
        mujoco.mj_forward(self.model, self.data)
        self.perturbation = perturbation
        # robosuite's reset may rebuild the controllers that the stepper reads its goals from
        self._stepper = OscStepper(self.env) if self.use_osc_stepper else None
        self._success_streak = 0
        self.steps = 0
        return self.observation(render)

    def _apply_layout(self, rng, perturbation: Perturbation):
        m, d = self.model, self.data
        T_world_tcp0 = self._world_tcp_poses()
        q0 = d.qpos.copy()
        pivot = self._canonical["table_offset"]
        for tries in range(1, 51):
            d.qpos[:] = q0
            base, scene = sample_rigid_mutation(rng, self.spec.layout_mutation), sample_rigid_mutation(rng, self.spec.layout_mutation)
            T_pivot = make_transform(t=pivot)
            T_scene = T_pivot @ scene.T @ invert_transform(T_pivot)  # about the table-top centre
            self._move_bodies([self._canonical["table"]], T_scene)
            self._move_free_objects(T_scene)
            # One rigid motion about the first base origin: a multi-arm robot moves as one body,
            # so its arms keep their relative placement (and its forward kinematics stays exact).
            pivot_base = make_transform(t=self._canonical["roots"][0][1])
            self._move_bodies(self._canonical["roots"], pivot_base @ base.T @ invert_transform(pivot_base))
            mujoco.mj_forward(m, d)
            if self._solve_ik(T_world_tcp0):
                self._set_table_offset((T_scene @ np.r_[pivot, 1.0])[:3])
                perturbation.base, perturbation.scene, perturbation.layout_tries = base, scene, tries
                return
        raise RuntimeError(f"{self.task}/{self.robot.name}: no reachable layout in 50 samples (seed {perturbation.seed})")

    def _move_bodies(self, bodies, T_world_delta):
        """Pre-multiply the canonical pose of world-attached bodies by a world-frame transform."""
        m = self.model
        for body, pos, quat in bodies:
            m.body_pos[body], m.body_quat[body] = _to_mujoco_pose(T_world_delta @ _from_mujoco_pose(pos, quat))

    def _move_free_objects(self, T_world_delta):
        m, d = self.model, self.data
        for j in range(m.njnt):
            if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
                continue
            a = m.jnt_qposadr[j]
            d.qpos[a : a + 3], d.qpos[a + 3 : a + 7] = _to_mujoco_pose(T_world_delta @ _from_mujoco_pose(d.qpos[a : a + 3], d.qpos[a + 3 : a + 7]))

    def _world_tcp_poses(self) -> dict[str, np.ndarray]:
        mujoco.mj_forward(self.model, self.data)
        T_world_base = self.robot.base_pose(self.model, self.data)
        return {arm: T_world_base @ T for arm, T in self.robot.tcp_poses(self.model, self.data).items()}

    def _solve_ik(self, targets: dict[str, np.ndarray], iters: int = 200, tol_pos=1e-3, tol_rot=1e-2) -> bool:
        """Damped least squares on the arm joints so each TCP reaches its world target; False if unreachable."""
        m, d = self.model, self.data
        for arm, spec in self.robot.arms.items():
            joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in spec.joints]
            qadr = np.array([m.jnt_qposadr[j] for j in joints])
            dadr = np.array([m.jnt_dofadr[j] for j in joints])
            lo, hi = m.jnt_range[joints, 0], m.jnt_range[joints, 1]
            limited = m.jnt_limited[joints].astype(bool)
            site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, spec.tcp_site)
            target = targets[arm] @ invert_transform(spec.T_site_tcp)
            jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            ok = False
            for _ in range(iters):
                mujoco.mj_fwdPosition(m, d)
                current = site_pose(m, d, spec.tcp_site)
                e_pos = target[:3, 3] - current[:3, 3]
                e_rot = Rotation.from_matrix(target[:3, :3] @ current[:3, :3].T).as_rotvec()
                if np.linalg.norm(e_pos) < tol_pos and np.linalg.norm(e_rot) < tol_rot:
                    ok = True
                    break
                mujoco.mj_jacSite(m, d, jacp, jacr, site)
                J = np.vstack([jacp[:, dadr], jacr[:, dadr]])
                e = np.r_[e_pos, e_rot]
                dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), e)
                q = d.qpos[qadr] + dq
                d.qpos[qadr] = np.where(limited, np.clip(q, lo, hi), q)
            if not ok:
                return False
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        return True

    def _apply_camera(self, rng, perturbation: Perturbation):
        m, d = self.model, self.data
        cam, pos0, quat0 = self._canonical["cam"]
        m.cam_pos[cam], m.cam_quat[cam] = pos0, quat0
        mujoco.mj_forward(m, d)
        _, T_world_cam0 = camera_from_mujoco(m, d, self.spec.third_person, 2, 2)
        roi = self.spec.roi
        for tries in range(1, self.spec.visibility.max_tries + 1):
            mutation = sample_camera_mutation(rng, self.spec.camera_mutation)
            T_world_cam = mutated_camera_pose(T_world_cam0, roi.center, mutation, self.spec.camera_mutation.min_distance_m)
            self._set_camera_pose(cam, T_world_cam)
            mujoco.mj_forward(m, d)
            frame = self._vis_renderer.render(d, self.spec.third_person)
            points = aligned_vertex_map(frame.depth, frame.K, frame.T_world_cam)
            if points_in_roi(points, roi.center, roi.size) >= self.spec.visibility.min_points:
                perturbation.camera, perturbation.camera_tries = mutation, tries
                perturbation.extra["T_world_cam"] = T_world_cam.tolist()
                return
        raise RuntimeError(f"{self.task}: no camera pose passed the visibility filter in {tries} samples")

    def _set_camera_pose(self, cam: int, T_world_cam: np.ndarray):
        m, d = self.model, self.data
        parent = m.cam_bodyid[cam]
        T_world_parent = make_transform(d.xmat[parent].reshape(3, 3), d.xpos[parent])
        T_parent_cam = invert_transform(T_world_parent) @ T_world_cam
        m.cam_pos[cam] = T_parent_cam[:3, 3]
        m.cam_quat[cam] = Rotation.from_matrix(T_parent_cam[:3, :3] @ R_GL_CV).as_quat(scalar_first=True)

    def step(self, action, render: bool = True) -> tuple[dict, bool]:
        """Apply one action; returns (observation, success), where success held for the configured streak.

        ``render=False`` leaves the camera entries of the observation empty (for state-based experts).
        """
        action = np.asarray(action, dtype=np.float64)
        if self._stepper is not None:
            self._stepper.step(action)
        else:
            self.env.step(action)
        self.steps += 1
        self._success_streak = self._success_streak + 1 if self.env._check_success() else 0
        return self.observation(render), self._success_streak >= self.spec.success_hold_steps

    def observation(self, render: bool = True) -> dict:
        m, d = self.model, self.data
        frames = [self._renderer.render(d, cam) for cam in self.cameras] if render else []
        T_world_base = self.robot.base_pose(m, d)
        joint_adr = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in self.robot.joint_names]
        return {
            "images": {f.name: f.rgb for f in frames},
            "depth": {f.name: f.depth for f in frames},
            "K": {f.name: f.K for f in frames},
            "T_world_cam": {f.name: f.T_world_cam for f in frames},
            "joint_positions": d.qpos[joint_adr].copy(),
            "T_world_base": T_world_base,
            "T_base_tcp": self.robot.tcp_poses(m, d),
            "gripper": self.robot.gripper_state(m, d),
            "instruction": str(self.spec.instruction),
            "object_poses": self.object_poses(),
            # Forced: robosuite's own per-step observables can lag a step when their sampling
            # timer rounds the wrong way, which made experts' runs differ by a step.
            "privileged": self.env._get_observations(force_update=True),
        }

    def object_poses(self) -> dict[str, np.ndarray]:
        """``T_world_obj`` of each of the task's objects (``objects`` in its benchmark config), from the simulator."""
        out = {}
        for name in self.spec.get("objects") or []:
            obj = getattr(self.env, name, None)  # robosuite keeps each task object as an attribute
            body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, obj.root_body) if obj is not None else -1
            if body < 0:
                raise ValueError(f"task {self.task!r}: the robosuite environment has no object {name!r}")
            out[name] = _from_mujoco_pose(self.data.xpos[body], self.data.xquat[body])
        return out

    def close(self):
        self._renderer.close()
        self._vis_renderer.close()
        self.env.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _from_mujoco_pose(pos, quat_wxyz) -> np.ndarray:
    """``T`` from a MuJoCo position and scalar-first quaternion."""
    return make_transform(Rotation.from_quat(quat_wxyz, scalar_first=True).as_matrix(), pos)


def _to_mujoco_pose(T) -> tuple[np.ndarray, np.ndarray]:
    """(position, scalar-first quaternion) of ``T``, as MuJoCo stores poses."""
    return T[:3, 3].copy(), Rotation.from_matrix(T[:3, :3]).as_quat(scalar_first=True)


@dataclass
class EpisodeResult:
    task: str
    robot: str
    condition: str
    seed: int
    success: bool
    steps: int
    seconds: float
    perturbation: dict
    #: Where a failure happened (``OutcomeTracker``): the closest any TCP came to the task's first object (m),
    #: and the most that object rose above its height at reset (m); None for a task without objects.
    min_tcp_object_m: float | None = None
    max_object_lift_m: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


class OutcomeTracker:
    """Per step of an episode, the closest TCP-to-object distance and the object's rise, for the task's first
    object: what tells a missed reach from a missed grasp from a drop, when an episode fails."""

    def __init__(self, obs: dict):
        poses = obs.get("object_poses") or {}
        self.name = next(iter(poses), None)
        self.z0 = float(poses[self.name][2, 3]) if self.name else None
        self.min_distance, self.max_lift = np.inf, -np.inf

    def update(self, obs: dict):
        if self.name is None:
            return
        T_world_obj = obs["object_poses"][self.name]
        tcps = [obs["T_world_base"] @ T for T in obs["T_base_tcp"].values()]
        self.min_distance = min(self.min_distance, min(float(np.linalg.norm(T[:3, 3] - T_world_obj[:3, 3])) for T in tcps))
        self.max_lift = max(self.max_lift, float(T_world_obj[2, 3]) - self.z0)

    def fields(self) -> dict:
        if self.name is None:
            return {}
        return {"min_tcp_object_m": self.min_distance, "max_object_lift_m": self.max_lift}


def rollout(policy, task: str, robot: str, condition: str, seed: int, env: BenchmarkEnv | None = None) -> EpisodeResult:
    """Run one seeded episode of ``policy`` (any object with ``act(observation) -> action chunk``).

    A policy's ``needs_images`` (read before every step) says whether the next observation must carry
    camera images: False for the scripted experts, True only on replanning steps for a chunk controller.
    """
    own = env is None
    env = env or BenchmarkEnv(task, robot)
    start = time.perf_counter()
    try:
        if hasattr(policy, "reset"):
            policy.reset(seed)
        obs = env.reset(seed, condition, render=getattr(policy, "needs_images", True))
        outcome = OutcomeTracker(obs)
        outcome.update(obs)
        success = False
        while env.steps < env.spec.horizon and not success:
            for action in np.atleast_2d(policy.act(obs)):
                obs, success = env.step(action, render=getattr(policy, "needs_images", True))
                outcome.update(obs)
                if success or env.steps >= env.spec.horizon:
                    break
        return EpisodeResult(task, robot, condition, seed, bool(success), env.steps, time.perf_counter() - start,
                             env.perturbation.to_dict(), **outcome.fields())
    finally:
        if own:
            env.close()
