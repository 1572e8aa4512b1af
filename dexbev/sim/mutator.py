"""Applying the benchmark's perturbations to a robosuite scene in place: the layout (table and scene moved
together, the robot base moved on its own, the arm re-solved by IK to keep its TCP), the third-person
camera (moved until it passes the visibility filter) and the wrist cameras' mounts on their hands.

The canonical model values are read once; ``restore()`` puts them back before every reset, since a soft
reset keeps the model's edits and a hard one would rebuild the model. Sampling the mutations is
``dexbev.sim.perturbation``; stepping the scene is ``dexbev.sim.benchmark``.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from dexbev.geometry.camera import aligned_vertex_map
from dexbev.geometry.se3 import invert_transform, make_transform
from dexbev.robots import Robot, site_pose
from dexbev.sim.cameras import R_GL_CV, RgbdRenderer, camera_from_mujoco, camera_id
from dexbev.sim.perturbation import (
    Perturbation,
    layout_part_of,
    mutated_camera_pose,
    points_in_roi,
    sample_camera_mutation,
    sample_rigid_mutation,
)
from dexbev.sim.render_mesh import RENDER_MESHES, RenderMeshes


class SceneMutator:
    """Applies one sampled ``Perturbation`` to a robosuite environment's MuJoCo model and state."""

    def __init__(self, env, spec, robot: Robot, task: str, render_meshes: RenderMeshes | None = RENDER_MESHES):
        self.env, self.spec, self.robot, self.task = env, spec, robot, task
        self.model, self.data = env.sim.model._model, env.sim.data._data
        vis_h, vis_w = spec.visibility.render_size
        self._vis_renderer = RgbdRenderer(self.model, vis_w, vis_h, render_meshes)
        self.canonical = self._read_canonical()

    def close(self):
        self._vis_renderer.close()

    def _root_bodies(self) -> list[int]:
        bodies = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, r.robot_model.root_body) for r in self.env.robots
        ]
        if any(self.model.body_parentid[b] != 0 for b in bodies):
            raise RuntimeError(f"{self.task}: robot root bodies must be children of the world to be moved")
        return bodies

    def _read_canonical(self) -> dict:
        m = self.model
        cam = camera_id(m, self.spec.third_person)
        table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "table")
        roots = self._root_bodies()
        wrist = [camera_id(m, name) for name in self.spec.get("wrist", [])]
        return {
            "cam": (cam, m.cam_pos[cam].copy(), m.cam_quat[cam].copy()),
            "wrist": [(w, m.cam_pos[w].copy(), m.cam_quat[w].copy()) for w in wrist],
            "table": (table, m.body_pos[table].copy(), m.body_quat[table].copy()),
            "roots": [(b, m.body_pos[b].copy(), m.body_quat[b].copy()) for b in roots],
            "table_offset": np.array(self.env.table_offset, dtype=np.float64).copy(),
        }

    def restore(self):
        c, m = self.canonical, self.model
        cam, pos, quat = c["cam"]
        m.cam_pos[cam], m.cam_quat[cam] = pos, quat
        for w, pos, quat in c["wrist"]:
            m.cam_pos[w], m.cam_quat[w] = pos, quat
        for body, pos, quat in [c["table"], *c["roots"]]:
            m.body_pos[body], m.body_quat[body] = pos, quat
        self._set_table_offset(c["table_offset"])

    def _set_table_offset(self, offset):
        # robosuite's success checks read the table height from these (plain Python) attributes.
        self.env.table_offset = np.array(offset)
        self.env.model.mujoco_arena.table_offset = np.array(offset)

    def apply_layout(self, rng, perturbation: Perturbation, part: str | None = None):
        """Move the robot base and the scene (table and objects) by one reachable draw; with ``part``, only that
        part of the draw (``dexbev.protocol.LAYOUT_PARTS``)."""
        m, d = self.model, self.data
        T_world_tcp0 = self._world_tcp_poses()
        q0 = d.qpos.copy()
        pivot = self.canonical["table_offset"]
        for tries in range(1, 51):
            d.qpos[:] = q0
            base, scene = layout_part_of(
                sample_rigid_mutation(rng, self.spec.layout_mutation),
                sample_rigid_mutation(rng, self.spec.layout_mutation),
                part,
            )
            T_pivot = make_transform(t=pivot)
            T_scene = T_pivot @ scene.T @ invert_transform(T_pivot)  # about the table-top centre
            self._move_bodies([self.canonical["table"]], T_scene)
            self._move_free_objects(T_scene)
            # One rigid motion about the first base origin: a multi-arm robot moves as one body,
            # so its arms keep their relative placement (and its forward kinematics stays exact).
            pivot_base = make_transform(t=self.canonical["roots"][0][1])
            self._move_bodies(self.canonical["roots"], pivot_base @ base.T @ invert_transform(pivot_base))
            mujoco.mj_forward(m, d)
            if self._solve_ik(T_world_tcp0):
                self._set_table_offset((T_scene @ np.r_[pivot, 1.0])[:3])
                perturbation.base, perturbation.scene, perturbation.layout_tries = base, scene, tries
                if part is not None:
                    perturbation.extra["layout_part"] = part
                return
        raise RuntimeError(
            f"{self.task}/{self.robot.name}: no reachable layout in 50 samples (seed {perturbation.seed})"
        )

    def _move_bodies(self, bodies, T_world_delta):
        """Pre-multiply the canonical pose of world-attached bodies by a world-frame transform."""
        m = self.model
        for body, pos, quat in bodies:
            m.body_pos[body], m.body_quat[body] = to_mujoco_pose(T_world_delta @ from_mujoco_pose(pos, quat))

    def _move_free_objects(self, T_world_delta):
        m, d = self.model, self.data
        for j in range(m.njnt):
            if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
                continue
            a = m.jnt_qposadr[j]
            d.qpos[a : a + 3], d.qpos[a + 3 : a + 7] = to_mujoco_pose(
                T_world_delta @ from_mujoco_pose(d.qpos[a : a + 3], d.qpos[a + 3 : a + 7])
            )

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

    def apply_camera(self, rng, perturbation: Perturbation):
        m, d = self.model, self.data
        cam, pos0, quat0 = self.canonical["cam"]
        m.cam_pos[cam], m.cam_quat[cam] = pos0, quat0
        mujoco.mj_forward(m, d)
        _, T_world_cam0 = camera_from_mujoco(m, d, self.spec.third_person, 2, 2)
        roi = self.spec.roi
        for tries in range(1, self.spec.visibility.max_tries + 1):
            mutation = sample_camera_mutation(rng, self.spec.camera_mutation)
            T_world_cam = mutated_camera_pose(
                T_world_cam0, roi.center, mutation, self.spec.camera_mutation.min_distance_m
            )
            self._set_camera_pose(cam, T_world_cam)
            mujoco.mj_forward(m, d)
            frame = self._vis_renderer.render(d, self.spec.third_person)
            points = aligned_vertex_map(frame.depth, frame.K, frame.T_world_cam)
            if points_in_roi(points, roi.center, roi.size) >= self.spec.visibility.min_points:
                perturbation.camera, perturbation.camera_tries = mutation, tries
                perturbation.extra["T_world_cam"] = T_world_cam.tolist()
                return
        raise RuntimeError(f"{self.task}: no camera pose passed the visibility filter in {tries} samples")

    def apply_mount(self, rng, perturbation: Perturbation):
        """Move each wrist camera on its hand by a sampled rigid motion in the camera's own (OpenCV) frame."""
        m = self.model
        for (w, pos, quat), name in zip(self.canonical["wrist"], self.spec.wrist):
            mutation = sample_rigid_mutation(rng, self.spec.mount_mutation)
            T_parent_cam = from_mujoco_pose(pos, quat)
            T_parent_cam[:3, :3] = T_parent_cam[:3, :3] @ R_GL_CV  # MuJoCo's camera axes -> OpenCV's
            moved = T_parent_cam @ mutation.T
            m.cam_pos[w] = moved[:3, 3]
            m.cam_quat[w] = Rotation.from_matrix(moved[:3, :3] @ R_GL_CV).as_quat(scalar_first=True)
            perturbation.mounts[name] = mutation

    def _set_camera_pose(self, cam: int, T_world_cam: np.ndarray):
        m, d = self.model, self.data
        parent = m.cam_bodyid[cam]
        T_world_parent = make_transform(d.xmat[parent].reshape(3, 3), d.xpos[parent])
        T_parent_cam = invert_transform(T_world_parent) @ T_world_cam
        m.cam_pos[cam] = T_parent_cam[:3, 3]
        m.cam_quat[cam] = Rotation.from_matrix(T_parent_cam[:3, :3] @ R_GL_CV).as_quat(scalar_first=True)


def from_mujoco_pose(pos, quat_wxyz) -> np.ndarray:
    """``T`` from a MuJoCo position and scalar-first quaternion."""
    return make_transform(Rotation.from_quat(quat_wxyz, scalar_first=True).as_matrix(), pos)


def to_mujoco_pose(T) -> tuple[np.ndarray, np.ndarray]:
    """(position, scalar-first quaternion) of ``T``, as MuJoCo stores poses."""
    return T[:3, 3].copy(), Rotation.from_matrix(T[:3, :3]).as_quat(scalar_first=True)
