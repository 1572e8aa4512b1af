"""The paper's perturbation protocol (Appendix C), seeded and recorded.

* **Camera mutation**: the third-person camera orbits the scene centre: azimuth about the world z
  axis uniform over a 140 deg range, tilt (elevation) over 60 deg, roll about its optical axis over
  60 deg, and its distance to the scene centre uniform over a 1 m interval centred on the canonical
  distance. A sampled pose is kept only if enough depth points fall inside the task's RoI.
* **Layout mutation**: the robot base and the scene (table and objects) are each moved by up to
  10 cm and 5 deg on x, y and z; the arm's start pose is then re-solved so that its TCP keeps its
  canonical world pose, and unreachable samples are rejected.
* **Mount mutation** (ours, not the paper's): each wrist camera's mount on its hand is moved, as a lab's own
  bracket would place it, by up to ``mount_mutation.translation_m`` along and ``rotation_deg`` about each of
  the camera's own axes. The calibration stays known: the observation's ``T_world_cam`` follows the mount, as a
  hand-eye calibration would give it.

The conditions that combine them are named in ``dexbev.protocol``. Everything sampled is a plain dict
(``Perturbation.to_dict``) stored with each episode and result; the same seed gives the same perturbation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from dexbev.geometry.camera import look_at
from dexbev.geometry.se3 import make_transform


@dataclass
class CameraMutation:
    azimuth_deg: float
    tilt_deg: float
    roll_deg: float
    distance_delta_m: float


@dataclass
class RigidMutation:
    translation_m: list[float]
    rotation_deg: list[float]  # extrinsic x, y, z

    @property
    def T(self) -> np.ndarray:
        return make_transform(
            Rotation.from_euler("xyz", self.rotation_deg, degrees=True).as_matrix(), self.translation_m
        )


@dataclass
class Perturbation:
    condition: str
    seed: int
    camera: CameraMutation | None = None
    base: RigidMutation | None = None
    scene: RigidMutation | None = None
    camera_tries: int = 0
    layout_tries: int = 0
    mounts: dict[str, RigidMutation] = field(default_factory=dict)  # wrist camera -> its mount's move
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def sample_camera_mutation(rng: np.random.Generator, cfg) -> CameraMutation:
    return CameraMutation(
        azimuth_deg=float(rng.uniform(-0.5, 0.5) * cfg.azimuth_deg),
        tilt_deg=float(rng.uniform(-0.5, 0.5) * cfg.tilt_deg),
        roll_deg=float(rng.uniform(-0.5, 0.5) * cfg.roll_deg),
        distance_delta_m=float(rng.uniform(-0.5, 0.5) * cfg.distance_m),
    )


def sample_rigid_mutation(rng: np.random.Generator, cfg) -> RigidMutation:
    return RigidMutation(
        translation_m=rng.uniform(-cfg.translation_m, cfg.translation_m, 3).tolist(),
        rotation_deg=rng.uniform(-cfg.rotation_deg, cfg.rotation_deg, 3).tolist(),
    )


def layout_part_of(base: RigidMutation, scene: RigidMutation, part: str | None) -> tuple[RigidMutation, RigidMutation]:
    """The base and scene moves of a layout draw with everything but ``part`` (``dexbev.protocol.LAYOUT_PARTS``)
    undone; ``None`` keeps the whole draw."""
    if part is None:
        return base, scene
    zero = [0.0, 0.0, 0.0]
    t, r = list(scene.translation_m), list(scene.rotation_deg)
    kept = {
        "base_shift": (RigidMutation(list(base.translation_m), zero), None),
        "base_turn": (RigidMutation(zero, list(base.rotation_deg)), None),
        "table_shift": (None, RigidMutation(t, zero)),
        "table_height": (None, RigidMutation([0.0, 0.0, t[2]], zero)),
        "table_tilt": (None, RigidMutation(zero, [r[0], r[1], 0.0])),
        "table_turn": (None, RigidMutation(zero, [0.0, 0.0, r[2]])),
    }
    if part not in kept:
        raise ValueError(f"unknown layout part {part!r}; expected one of {sorted(kept)}")
    new_base, new_scene = kept[part]
    return new_base or RigidMutation(zero, zero), new_scene or RigidMutation(zero, zero)


def mutated_camera_pose(T_world_cam0: np.ndarray, centre, m: CameraMutation, min_distance: float) -> np.ndarray:
    """The canonical camera moved on its orbit around ``centre`` and rolled about its optical axis."""
    centre = np.asarray(centre, dtype=np.float64)
    offset = T_world_cam0[:3, 3] - centre
    distance = np.linalg.norm(offset)
    azimuth = np.arctan2(offset[1], offset[0]) + np.deg2rad(m.azimuth_deg)
    elevation = np.clip(np.arcsin(offset[2] / distance) + np.deg2rad(m.tilt_deg), np.deg2rad(5), np.deg2rad(89))
    distance = max(distance + m.distance_delta_m, min_distance)
    eye = centre + distance * np.array(
        [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)]
    )
    T = look_at(eye, centre)
    roll = Rotation.from_euler("z", m.roll_deg, degrees=True).as_matrix()  # about the optical axis
    T[:3, :3] = T[:3, :3] @ roll
    return T


def points_in_roi(points: np.ndarray, center, size) -> int:
    """How many finite points (..., 3) lie inside the axis-aligned RoI box."""
    p = points.reshape(-1, 3)
    half = np.asarray(size) / 2
    with np.errstate(invalid="ignore"):
        inside = np.all(np.abs(p - np.asarray(center)) <= half, axis=1)
    return int(inside.sum())
