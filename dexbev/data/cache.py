"""The BEV cache: training-ready, memory-mappable samples built from an aligned store.

    <root>/cache.json                       index: fields, shapes, tasks, grid, shards, config hash
    <root>/shards/episode_000000/<field>.npy one ``.npy`` per field, opened with ``mmap_mode="r"``

Per sample (one per aligned frame, or every ``sample_spacing_s`` of normalised time):

* ``bev_rgb`` (R, R, 3) uint8 and ``bev_height`` (R, R) float16 (NaN where no camera saw the cell: the
  *observed* mask); the BEV vertex map is ``(x_c, y_c, height)`` with the grid's cell centres (the loader
  builds it on request). With ``bev.robot_layer`` these hold the scene without the robot's own pixels, and
  ``bev_robot`` (R, R, 2) float16 is the robot layer, the ``[top, bottom]`` height of the robot's surface
  over each cell from its model at the frame's joint state (``dexbev.data.robot_layer``);
* per camera ``<cam>.rgb`` (h, w, 3) uint8 resized to ``view_size``, and ``<cam>.vertex``
  (h, w, 3) float16 in the BEV frame when the view has depth; always ``<cam>.K`` (resized) and
  ``<cam>.T_bev_cam``, the inputs of the vertex spectrum for views without depth;
* ``proprio`` (20,) float32 and ``arm_mask`` (2,) bool in ``dexbev.layout``'s layout (docs/geometry.md), and
  ``T_bev_base`` (4, 4), the robot base in the BEV frame (for policies that work in the base frame);
* ``actions`` (M, 20) float32: the TCP spline at ``tau + m * chunk_spacing_s``, m = 1..M;
* ``task_id`` int32, an index into ``cache.json``'s ``tasks``; ``episode_index``, ``frame_index``, ``tau``;
* ``object_state`` (9K,) float32, ``[x, y, z, r6d]`` per object in the BEV frame, for sim-born data that
  records the simulator's object poses (the privileged-state policy's input; vision policies never read it).

How each field's rows are stored (``.npy`` for the small ones; PNG for images, zstd for float16 maps, a camera's
vertex map as its quantised depth, lifted again on read) is ``dexbev.data.cache_rows``; the index's ``storage``
names each field's codec, and ``BevCacheDataset`` reads them all alike. Each episode is one shard, written to a
temporary folder and renamed; ``dexbev.data.cache_build`` builds them (in
processes, or as the graph's steps) under a partial folder and swaps the finished cache into place.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from dexbev.data.cache_rows import codec_of, to_float16, write_field
from dexbev.data.checks import check_bev_cameras
from dexbev.data.robot_layer import RobotMasking, scene_bev
from dexbev.data.stages import CACHE_FORMAT
from dexbev.data.store import EpisodeStore
from dexbev.geometry import BevGrid, CameraView, aligned_vertex_map, scale_intrinsics
from dexbev.geometry.se3 import matrix_to_rot6d, poses_to_transforms, quat_to_matrix
from dexbev.layout import STATE_DIM, pack_state
from dexbev.robots import robot_from_config
from dexbev.temporal import resample


@dataclass(frozen=True)
class CacheSpec:
    """What one shard holds, derived from the config and the aligned store (picklable for workers)."""

    aligned_root: str
    extent: float
    resolution: int
    z_min: float
    z_max: float
    fill: int
    chunk_steps: int
    chunk_spacing: float
    sample_spacing: float | None
    view_size: tuple[int, int]
    views: bool
    cameras: tuple[str, ...]
    depth_cameras: tuple[str, ...]
    tasks: tuple[str, ...]
    n_objects: int = 0
    robot_config: dict | None = None  # the robot's config (plain), when the robot layer is drawn
    robot_margin_px: int = 1
    bev_cameras: tuple[str, ...] | None = None  # the RGB-D cameras the BEV is built from (None: all of them)

    @property
    def robot_layer(self) -> bool:
        return self.robot_config is not None

    def grid_record(self) -> dict:
        """The BEV raster as the cache index (and every checkpoint trained on it) records it."""
        return {
            "extent": self.extent,
            "resolution": self.resolution,
            "z_min": self.z_min,
            "z_max": self.z_max,
            "fill": self.fill,
            "robot_layer": self.robot_layer,
            "robot_mask_margin_px": self.robot_margin_px,
            **({"cameras": list(self.bev_cameras)} if self.bev_cameras is not None else {}),  # only when set
        }

    def fields(self) -> dict[str, tuple[str, tuple[int, ...]]]:
        """field -> (dtype, per-sample shape)."""
        R, (h, w), M = self.resolution, self.view_size, self.chunk_steps
        out = {
            "bev_rgb": ("uint8", (R, R, 3)),
            "bev_height": ("float16", (R, R)),
            "proprio": ("float32", (STATE_DIM,)),
            "arm_mask": ("bool", (2,)),
            "actions": ("float32", (M, STATE_DIM)),
            "T_bev_base": ("float32", (4, 4)),
            "task_id": ("int32", ()),
            "episode_index": ("int32", ()),
            "frame_index": ("int32", ()),
            "tau": ("float64", ()),
        }
        if self.n_objects:
            out["object_state"] = ("float32", (9 * self.n_objects,))
        if self.robot_layer:
            out["bev_robot"] = ("float16", (R, R, 2))
        if self.views:
            for cam in self.cameras:
                out[f"{cam}.rgb"] = ("uint8", (h, w, 3))
                if cam in self.depth_cameras:
                    out[f"{cam}.vertex"] = ("float16", (h, w, 3))
                out[f"{cam}.K"] = ("float32", (3, 3))
                out[f"{cam}.T_bev_cam"] = ("float32", (4, 4))
        return out

    def storage(self) -> dict[str, str]:
        """field -> how its rows are stored (``dexbev.data.cache_rows.codec_of``)."""
        return {k: codec_of(k, d, s) for k, (d, s) in self.fields().items()}


def cache_spec(cfg: DictConfig, aligned: EpisodeStore) -> CacheSpec:
    """What every shard of this dataset's cache holds."""
    c = cfg.cache
    # The robot is drawn from its joint positions: a dataset that records none gets no robot layer (its index says so).
    robot_layer = bool(cfg.bev.get("robot_layer", False)) and bool(aligned.info.joint_names)
    bev_cameras = check_bev_cameras(cfg, aligned.info.cameras)
    return CacheSpec(
        aligned_root=str(aligned.root),
        extent=float(cfg.bev.extent),
        resolution=int(cfg.bev.resolution),
        z_min=float(cfg.bev.z_min),
        z_max=float(cfg.bev.z_max),
        fill=int(cfg.bev.get("fill", 0) or 0),
        chunk_steps=int(c.chunk_steps),
        chunk_spacing=float(c.chunk_spacing_s),
        sample_spacing=None if c.sample_spacing_s is None else float(c.sample_spacing_s),
        view_size=tuple(int(x) for x in c.view_size),
        views=bool(c.views),
        cameras=tuple(aligned.info.cameras),
        depth_cameras=tuple(k for k, v in aligned.info.cameras.items() if v["depth"]),
        tasks=tuple(sorted({e["task"] for e in aligned.info.episodes})),
        n_objects=len(aligned.info.objects),
        robot_config=OmegaConf.to_container(cfg.robot, resolve=True) if robot_layer else None,
        robot_margin_px=int(cfg.bev.get("robot_mask_margin_px", 1)),
        bev_cameras=bev_cameras,
    )


def fixed_to_tcp(T_ref_cam: np.ndarray, tcp_pose: np.ndarray, tol_m: float = 0.002, tol_deg: float = 0.5) -> bool:
    """Whether a camera rides on the TCP through an episode: ``T_tcp_cam`` stays within ``tol_m`` and ``tol_deg``
    of its first value (T_ref_cam (T, 4, 4), tcp_pose (T, 7) in the same reference frame)."""
    T_ref_tcp = poses_to_transforms(tcp_pose)
    T_tcp_cam = np.linalg.inv(T_ref_tcp) @ T_ref_cam
    dt = np.linalg.norm(T_tcp_cam[:, :3, 3] - T_tcp_cam[:1, :3, 3], axis=-1).max()
    cos = (np.trace(T_tcp_cam[:1, :3, :3].transpose(0, 2, 1) @ T_tcp_cam[:, :3, :3], axis1=1, axis2=2) - 1) / 2
    return bool(dt <= tol_m and np.degrees(np.arccos(np.clip(cos, -1, 1))).max() <= tol_deg)


def sample_frames(tau: np.ndarray, spacing: float | None) -> np.ndarray:
    """Aligned frames that become samples: all of them, or the first frame at or after each grid time."""
    if spacing is None:
        return np.arange(len(tau))
    grid = np.arange(tau[0], tau[-1] + 1e-12, spacing)
    return np.unique(np.clip(np.searchsorted(tau, grid), 0, len(tau) - 1))


def build_shard(spec: CacheSpec, i: int, shards_dir: str) -> dict:
    """Compute and write one episode's shard; returns its ``shard.json`` record."""

    store = EpisodeStore(spec.aligned_root)
    ep = store.read(i)
    frames = sample_frames(ep.tau, spec.sample_spacing)
    n = len(frames)
    fields, storage = spec.fields(), spec.storage()
    out = {k: np.zeros((n, *shape), dtype=dtype) for k, (dtype, shape) in fields.items() if storage[k] != "depth_zstd"}
    for k in [k for k, codec in storage.items() if codec == "depth_zstd"]:  # a vertex map is stored as its depth
        out[_depth_key(k)] = np.zeros((n, *fields[k][1][:2]), np.float32)
    _image_fields(spec, ep, frames, out)
    p, q, g = ep.tcp_pose[..., :3], ep.tcp_pose[..., 3:], ep.gripper
    out["proprio"][:], mask = pack_state(p[frames], q[frames], g[frames])
    out["arm_mask"][:] = mask
    out["T_bev_base"][:] = ep.T_ref_base[frames]
    query = (ep.tau[frames, None] + spec.chunk_spacing * np.arange(1, spec.chunk_steps + 1)[None]).reshape(-1)
    ap, aq, ag = resample(ep.tau, p, q, g, query)
    actions, _ = pack_state(ap, aq, ag)
    out["actions"][:] = actions.reshape(n, spec.chunk_steps, STATE_DIM)
    if spec.n_objects:
        out["object_state"][:] = object_state(ep.object_pose[frames])
    out["task_id"][:] = [spec.tasks.index(ep.tasks[f]) for f in frames]
    out["episode_index"][:] = ep.index
    out["frame_index"][:] = frames
    out["tau"][:] = ep.tau[frames]
    if not np.all(np.isfinite(out["actions"])):
        raise ValueError(f"{spec.aligned_root} episode {ep.index}: the action chunks contain NaN or inf")
    if np.isinf(out["bev_height"]).any():  # float16 overflows past 65504 m
        f = int(frames[np.flatnonzero(np.isinf(out["bev_height"]).reshape(n, -1).any(axis=1))[0]])
        raise ValueError(
            f"{spec.aligned_root} episode {ep.index} frame {f}: bev_height overflows float16 (a point over "
            "65 km from the BEV origin); check the camera extrinsics' units"
        )
    final = Path(shards_dir) / f"episode_{ep.index:06d}"
    tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for k, codec in storage.items():
        write_field(tmp, k, codec, out[_depth_key(k)] if codec == "depth_zstd" else out[k])
    observed = (~np.isnan(out["bev_height"])).reshape(n, -1).mean(axis=1)
    meta = {
        "episode_index": int(ep.index),
        "dir": f"shards/{final.name}",
        "samples": int(n),
        # The share of BEV cells some camera saw: its mean, and the least-seen sample (0: no camera saw anything).
        "observed_mean": float(observed.mean()) if n else 0.0,
        "observed_min": float(observed.min()) if n else 0.0,
        "on_tcp": [name for name, cam in ep.cameras.items() if fixed_to_tcp(cam.T_ref_cam, ep.tcp_pose[:, 0])],
    }
    (tmp / "shard.json").write_text(json.dumps(meta) + "\n")
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    return meta


def _image_fields(spec: CacheSpec, ep, frames: np.ndarray, out: dict) -> None:
    """Fill the BEV image, the robot layer and the camera views of the sampled ``frames`` into ``out``."""
    grid = BevGrid(spec.extent, spec.resolution, spec.z_min, spec.z_max, spec.fill)
    h, w = spec.view_size
    robot = _robot(json.dumps(spec.robot_config, sort_keys=True)) if spec.robot_layer else None
    if robot is not None and ep.joint_positions is None:
        raise ValueError(
            f"{spec.aligned_root} episode {ep.index}: bev.robot_layer draws the robot from its joint positions, "
            "and this episode records none; set bev.robot_layer: false for a dataset without joint positions"
        )
    masking = RobotMasking(margin_px=spec.robot_margin_px)
    storage = spec.storage()
    for j, f in enumerate(frames):
        views = [
            CameraView(cam.rgb[f], cam.depth[f], cam.K[f], cam.T_ref_cam[f], name)
            for name, cam in ep.cameras.items()
            if cam.depth is not None and (spec.bev_cameras is None or name in spec.bev_cameras)
        ]
        surface = None if robot is None else robot.surface(ep.joint_positions[f], ep.gripper[f])
        if views or surface is not None:
            scene = scene_bev(views, grid, surface, ep.T_ref_base[f], masking)
            out["bev_rgb"][j] = scene.image.rgb
            out["bev_height"][j] = scene.image.height
            if surface is not None:
                out["bev_robot"][j] = scene.robot_slab()
        else:
            out["bev_height"][j] = np.nan
        if spec.views:
            for name, cam in ep.cameras.items():
                view = view_sample(
                    cam.rgb[f],
                    None if cam.depth is None else cam.depth[f],
                    cam.K[f],
                    cam.T_ref_cam[f],
                    (h, w),
                    # stored as the depth, lifted again on read (dexbev.data.cache_rows)
                    lift=storage.get(f"{name}.vertex") != "depth_zstd",
                )
                for key, value in view.items():
                    out[f"{name}.{key}"][j] = value


@lru_cache(maxsize=4)
def _robot(config_json: str):
    """The robot of a cache spec, built once per worker process (its model compiles in about a second)."""
    return robot_from_config(OmegaConf.create(json.loads(config_json)))


def view_sample(
    rgb: np.ndarray,
    depth: np.ndarray | None,
    K: np.ndarray,
    T_bev_cam: np.ndarray,
    size: tuple[int, int],
    lift: bool = True,
) -> dict:
    """One camera frame as the cache (and the policy) sees it at ``size`` (h, w): ``rgb`` (area-resized),
    ``K`` (scaled), ``T_bev_cam``, and ``vertex`` (BEV frame, from nearest-resized depth) when it has depth;
    ``lift=False`` gives that ``depth`` instead of the vertex map (the cache stores it so)."""
    import cv2

    h, w = size
    K_small = scale_intrinsics(K, rgb.shape[:2], (h, w))
    out = {"rgb": cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA), "K": K_small, "T_bev_cam": T_bev_cam}
    if depth is not None:
        small = cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)
        if lift:
            out["vertex"] = aligned_vertex_map(small, K_small, T_bev_cam)
        else:
            out["depth"] = small
    return out


def _depth_key(vertex_field: str) -> str:
    return f"{vertex_field.removesuffix('.vertex')}.depth"


def bev_cell_template(cell_centers: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(R, R, 3) float16 ``(x_c, y_c, 0)`` of a grid's ``BevGrid.cell_centers()``: ``bev_vertex_map``'s start, made
    once per grid (converting the centres to float16 was most of a sample's BEV vertex map)."""
    xc, yc = cell_centers
    return np.stack([xc, yc, np.zeros_like(xc)], axis=-1).astype(np.float16)


def bev_vertex_map(height: np.ndarray, template: np.ndarray) -> np.ndarray:
    """The BEV vertex map ``(x_c, y_c, height)`` (R, R, 3) float16 of a height map, NaN where empty (docs/geometry.md);
    ``template`` is the grid's ``bev_cell_template``."""
    vertex = template.copy()
    vertex[..., 2] = height if height.dtype == np.float16 else to_float16(height)  # a live BEV's is float32
    vertex[np.isnan(vertex[..., 2])] = np.nan
    return vertex


def object_state(object_pose: np.ndarray) -> np.ndarray:
    """(..., K, 7) poses -> (..., 9K) ``[x, y, z, r6d]`` per object: the privileged-state policy's input."""

    pose = np.asarray(object_pose, np.float64)
    per_object = np.concatenate([pose[..., :3], matrix_to_rot6d(quat_to_matrix(pose[..., 3:]))], axis=-1)
    return per_object.reshape(pose.shape[:-2] + (-1,))


def load_cache_index(root: str | Path) -> dict:
    path = Path(root) / "cache.json"
    if not path.exists():
        raise FileNotFoundError(f"{root}: not a BEV cache (no cache.json); build it with the bev_cache stage")
    index = json.loads(path.read_text())
    if index.get("format") != CACHE_FORMAT:
        raise ValueError(f"{path}: format {index.get('format')!r}, expected {CACHE_FORMAT!r}")
    return index
