"""The canonical episode: one in-memory layout for raw and aligned episodes, and its validation.

Every source (LeRobot, MCAP, sim) produces ``Episode`` objects, every alignment stage maps
episodes to episodes, and the store writes each one as a Parquet file with the schema below
(``dexbev.data.arrow``; ``docs/data.md`` documents the columns). Frame names follow
docs/design.md#conventions: the raw stage keeps
poses in the dataset's *world* frame, the aligned stage in the *BEV* frame, and the column names
say which (``agentview.T_world_cam`` vs ``agentview.T_bev_cam``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from dexbev.geometry.camera import check_intrinsics
from dexbev.geometry.se3 import check_quaternion, check_transform

Stage = Literal["raw", "aligned"]
#: The frame poses are expressed in, per stage.
REFERENCE_FRAME: dict[str, str] = {"raw": "world", "aligned": "bev"}
#: A TCP pose: position (m) then quaternion ``[x, y, z, w]``.
POSE_FIELDS = ("x", "y", "z", "qx", "qy", "qz", "qw")
#: Positions (TCP, base, cameras) farther than this from their frame's origin are a unit or data error.
MAX_POSITION_M = 100.0
#: Joint values beyond this (radians, or metres for prismatic joints) are a unit or data error.
MAX_JOINT_VALUE = 100.0


@dataclass(eq=False)
class CameraFrames:
    """One camera over an episode: images, optional metric depth, and per-frame calibration."""

    rgb: np.ndarray  # (T, H, W, 3) uint8
    depth: np.ndarray | None  # (T, H, W) float32 metres, or None when the view has no depth
    K: np.ndarray  # (T, 3, 3) OpenCV pinhole, pixels
    T_ref_cam: np.ndarray  # (T, 4, 4) camera pose in the stage's reference frame (world or BEV)

    @property
    def size(self) -> tuple[int, int]:
        return int(self.rgb.shape[1]), int(self.rgb.shape[2])

    def is_static(self, tol: float = 1e-6) -> bool:
        """True when the camera does not move during the episode (a fixed, not a wrist, camera)."""
        return bool(np.abs(self.T_ref_cam - self.T_ref_cam[:1]).max() <= tol)


@dataclass(eq=False)
class Episode:
    """One episode in the canonical layout. ``A`` arms, ``J`` joints, ``T`` frames."""

    index: int
    timestamps: np.ndarray  # (T,) seconds, strictly increasing
    tasks: list[str]  # (T,) the instruction per frame
    gripper: np.ndarray  # (T, A) in [0 open, 1 closed]
    cameras: dict[str, CameraFrames]
    joint_positions: np.ndarray | None = None  # (T, J) radians / metres, in the robot's joint order
    tcp_pose: np.ndarray | None = (
        None  # (T, A, 7): raw = the dataset's own EE field (base frame); aligned = FK (BEV frame)
    )
    T_ref_base: np.ndarray | None = None  # (T, 4, 4) robot base pose in the reference frame
    action: np.ndarray | None = None  # (T, D) the source's own action vector, kept for reference
    tau: np.ndarray | None = None  # (T,) speed-normalised time (aligned stage only)
    object_pose: np.ndarray | None = None  # (T, K, 7) privileged object poses (sim-born data), in the reference frame
    meta: dict = field(default_factory=dict)  # per-episode facts: seed, perturbation, T_world_bev, statistics

    @property
    def n_frames(self) -> int:
        return len(self.timestamps)

    @property
    def n_arms(self) -> int:
        return int(self.gripper.shape[1])

    def where(self, frame: int | None = None, source: str = "") -> str:
        """``"<source> episode 3 frame 17"``: the location quoted by error messages."""
        text = f"{source} episode {self.index}".strip()
        return text if frame is None else f"{text} frame {frame}"

    def validate(self, source: str = "", depth_range_m: tuple[float, float] = (0.01, 20.0)) -> Episode:
        """Check the conventions; a ``ValueError`` names the source, episode, frame and rule broken."""
        n = self.n_frames
        t = np.asarray(self.timestamps, dtype=np.float64)
        if t.ndim != 1 or n < 2:
            raise ValueError(f"{self.where(None, source)}: an episode needs at least 2 frames, got {n}")
        bad = np.flatnonzero(~np.isfinite(t) | np.r_[False, np.diff(t) <= 0])
        if len(bad):
            f = int(bad[0])
            if not np.isfinite(t[f]):
                raise ValueError(f"{self.where(f, source)}: timestamp {float(t[f])!r} is not finite")
            raise ValueError(
                f"{self.where(f, source)}: timestamps are not monotonic "
                f"({float(t[f])!r} s follows {float(t[f - 1])!r} s at frame {f - 1})"
            )
        _check_rows(self, "tasks", len(self.tasks), n, source)
        _check_shape(self, "gripper", self.gripper, (n, None), source)
        if self.joint_positions is not None:
            _check_shape(self, "joint_positions", self.joint_positions, (n, None), source)
            _check_magnitude(
                self, "joint position", np.abs(self.joint_positions), MAX_JOINT_VALUE, "rad (or m)", source
            )
        if self.tcp_pose is not None:
            _check_shape(self, "tcp_pose", self.tcp_pose, (n, self.n_arms, 7), source)
            _check_magnitude(
                self, "tcp_pose position", np.linalg.norm(self.tcp_pose[..., :3], axis=-1), MAX_POSITION_M, "m", source
            )
            norms = np.linalg.norm(self.tcp_pose[..., 3:], axis=-1)
            bad = np.argwhere(np.abs(norms - 1.0) > 1e-3)
            if len(bad):
                f, a = (int(x) for x in bad[0])
                check_quaternion(self.tcp_pose[f, a, 3:], f"{self.where(f, source)} arm {a} tcp_pose quaternion")
        if self.T_ref_base is not None:
            _check_shape(self, "T_ref_base", self.T_ref_base, (n, 4, 4), source)
            for f in _distinct_frames(self.T_ref_base):
                check_transform(self.T_ref_base[f], f"{self.where(f, source)} base pose")
            _check_magnitude(
                self, "base position", np.linalg.norm(self.T_ref_base[:, :3, 3], axis=-1), MAX_POSITION_M, "m", source
            )
        if self.tau is not None:
            _check_shape(self, "tau", self.tau, (n,), source)
        if self.object_pose is not None:
            _check_shape(self, "object_pose", self.object_pose, (n, None, 7), source)
            _check_magnitude(
                self, "object position", np.linalg.norm(self.object_pose[..., :3], axis=-1), MAX_POSITION_M, "m", source
            )
        if not self.cameras:
            raise ValueError(f"{self.where(None, source)}: no cameras")
        for name, cam in self.cameras.items():
            _check_camera(self, name, cam, n, source, depth_range_m)
        return self


def _distinct_frames(T: np.ndarray) -> list[int]:
    """Frames whose matrix differs from the previous one: validating them covers every frame."""
    step = np.abs(np.diff(T.reshape(len(T), -1), axis=0))
    changed = np.r_[True, ~np.all(step == 0, axis=1)]  # a NaN differs from everything: its frame is checked
    return np.flatnonzero(changed).tolist()


def _check_magnitude(ep, what, values, limit, unit, source):
    """Refuse values whose magnitude no real robot data has (e.g. millimetres or degrees read as SI)."""
    bad = np.argwhere(np.asarray(values) > limit)
    if len(bad):
        f = int(bad[0][0])
        value = float(np.asarray(values)[tuple(bad[0])])
        raise ValueError(
            f"{ep.where(f, source)}: {what} {value:.6g} {unit} exceeds {limit:g} {unit}; "
            "is the unit wrong (mm, degrees) or the field mis-mapped?"
        )


def _check_rows(ep, what, got, n, source):
    if got != n:
        raise ValueError(f"{ep.where(None, source)}: {what} has {got} rows for {n} timestamps")


def _check_shape(ep, what, array, shape, source):
    array = np.asarray(array)
    ok = array.ndim == len(shape) and all(s is None or a == s for a, s in zip(array.shape, shape))
    if not ok:
        raise ValueError(f"{ep.where(None, source)}: {what} has shape {array.shape}, expected {shape}")
    if np.issubdtype(array.dtype, np.floating) and not np.all(np.isfinite(array)):
        f = int(np.argwhere(~np.isfinite(array.reshape(len(array), -1)))[0, 0])
        raise ValueError(f"{ep.where(f, source)}: {what} contains NaN or inf")


def _check_camera(ep: Episode, name: str, cam: CameraFrames, n: int, source: str, depth_range_m):
    where = f"{ep.where(None, source)} camera '{name}'"
    if cam.rgb.dtype != np.uint8 or cam.rgb.ndim != 4 or cam.rgb.shape[0] != n or cam.rgb.shape[3] != 3:
        raise ValueError(f"{where}: rgb must be uint8 (T={n}, H, W, 3), got {cam.rgb.dtype} {cam.rgb.shape}")
    h, w = cam.size
    if cam.depth is not None:
        if cam.depth.shape != (n, h, w):
            raise ValueError(
                f"{where}: depth has shape {cam.depth.shape[1:]} per frame but the image is {(h, w)}; "
                "depth must be pixel-aligned with its image"
            )
        if not np.issubdtype(cam.depth.dtype, np.floating):
            raise ValueError(
                f"{where}: depth must be float metres, got {cam.depth.dtype} (set the camera's depth_scale)"
            )
        check_depth_unit(cam.depth, where, depth_range_m)
    if cam.K.shape != (n, 3, 3) or cam.T_ref_cam.shape != (n, 4, 4):
        raise ValueError(
            f"{where}: K and T_ref_cam must be (T, 3, 3) and (T, 4, 4), got {cam.K.shape}, {cam.T_ref_cam.shape}"
        )
    for f in _distinct_frames(cam.K):
        check_intrinsics(cam.K[f], f"{ep.where(f, source)} camera '{name}' K", (h, w))
    for f in _distinct_frames(cam.T_ref_cam):
        check_transform(cam.T_ref_cam[f], f"{ep.where(f, source)} camera '{name}' extrinsics")
    _check_magnitude(
        ep, f"camera '{name}' position", np.linalg.norm(cam.T_ref_cam[:, :3, 3], axis=-1), MAX_POSITION_M, "m", source
    )


def check_depth_unit(depth: np.ndarray, where: str, depth_range_m=(0.01, 20.0)) -> None:
    """Refuse depth whose median valid value, in any frame, is implausible for metres (e.g. millimetres as
    metres), and a camera with no valid depth in any frame. The error names the first bad frame.

    Medians are taken over every 4th pixel of each row and column: cheap, and any unit error shows.
    """
    lo, hi = depth_range_m
    d = np.asarray(depth[:, ::4, ::4], np.float32)
    valid = np.isfinite(d) & (d > 0)
    counts = valid.reshape(len(d), -1).sum(axis=1)
    if not counts.any():
        raise ValueError(
            f"{where}: no valid depth in any frame (every value is NaN, zero or negative); "
            "map no depth for this camera to use its vertex spectrum instead"
        )
    medians = np.nanmedian(np.where(valid, d, np.nan).reshape(len(d), -1)[counts > 0], axis=1)
    frames = np.flatnonzero(counts > 0)
    bad = np.flatnonzero((medians < lo) | (medians > hi))
    if len(bad):
        f, median = int(frames[bad[0]]), float(medians[bad[0]])
        hint = (
            " It looks like millimetres labelled as metres; set the camera's depth_scale (e.g. 0.001)."
            if median > hi
            else ""
        )
        raise ValueError(
            f"{where} frame {f}: median depth {median:.4g} m is outside the plausible range [{lo:g}, {hi:g}] m.{hint}"
        )


def depth_warnings(depth: np.ndarray, where: str) -> list[str]:
    """Usable depth with problems worth recording: frames with no valid pixel, negative values."""
    out = []
    valid = np.isfinite(depth) & (depth > 0)
    empty = np.flatnonzero(~valid.reshape(len(depth), -1).any(axis=1))
    if len(empty):
        out.append(f"{where}: {len(empty)} of {len(depth)} frames have no valid depth (first: frame {int(empty[0])})")
    negative = int(np.count_nonzero(depth < 0))
    if negative:
        out.append(f"{where}: {negative} negative depth values (invalid; treated as holes)")
    return out
