"""The aligned stage: raw episodes -> spatially and temporally aligned episodes in the BEV frame.

Per episode, in order:

1. **BEV frame** ``T_world_bev`` (``bev.frame``: robot_base, or roi_bottom_center with ``bev.roi``
   configured or suggested from the first episode's clouds).
2. **Manual extrinsic overrides** (``cameras.<name>.extrinsic_override``), recorded in the provenance.
3. **Depth** for views without it (``alignment.depth.missing``: sim_replay or estimator).
4. **TCP** by forward kinematics of the robot model from the joint positions; when the dataset also
   has its own EE field, the offset between the two is reported.
5. **Re-expression**: base, TCP and camera poses become ``T_bev_*``.
6. **ICP** of static cameras against the reference camera (applied only when fitness improves).
7. **Temporal alignment** (``temporal``): the speed-normalised timeline ``tau``, near-static frames
   kept or dropped, and the chunk statistics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf
from scipy.spatial.transform import Rotation

from dexbev.align.depth import load_depth_estimator, replay_depth
from dexbev.align.frames import bev_square_box, heading_frame, roi_box_in_bev, roi_frame, suggest_roi
from dexbev.align.icp import cloud_in_bev, refine_extrinsics
from dexbev.align.table import table_frame, table_points
from dexbev.align.timeline import align_timeline, coefficient_of_variation
from dexbev.data.checks import check_dataset_config
from dexbev.data.episode import CameraFrames, Episode
from dexbev.data.plausibility import check_ee_near_fk, check_settings, check_tcp
from dexbev.data.stages import aligned_hash, camera_settings
from dexbev.data.store import DatasetInfo, EpisodeStore, StoreWriter, committed_store
from dexbev.geometry.se3 import invert_transform, poses_to_transforms, transforms_to_poses
from dexbev.progress import progress_bar
from dexbev.robots import Robot, robot_from_config


def episode_bev_frame(cfg: DictConfig, ep: Episode, roi: dict | None) -> np.ndarray:
    """``T_world_bev`` of an episode."""
    frame = cfg.bev.frame
    if frame == "robot_base":
        if ep.T_ref_base is None:
            raise ValueError(f"dataset '{cfg.name}' episode {ep.index}: bev.frame robot_base needs the base pose")
        return heading_frame(ep.T_ref_base[0])
    if frame == "roi_bottom_center":
        return roi_frame(roi)
    if frame == "table":
        return observed_table_frame(cfg, ep, roi)
    raise ValueError(f"dataset '{cfg.name}': bev.frame must be robot_base, roi_bottom_center or table, got {frame!r}")


def observed_table_frame(cfg: DictConfig, ep: Episode, roi: dict | None) -> np.ndarray:
    """``bev.frame: table``: the RoI's bottom centre moved onto the table plane that ``bev.table_camera`` sees in the
    episode's first frame (``dexbev.align.table``), so the table's height and tilt leave the BEV frame."""
    camera = cfg.bev.get("table_camera")
    where = f"dataset '{cfg.name}' episode {ep.index}"
    if roi is None or camera is None:
        raise ValueError(f"{where}: bev.frame table needs a configured bev.roi and bev.table_camera")
    if camera not in ep.cameras or ep.cameras[camera].depth is None:
        raise ValueError(f"{where}: bev.table_camera {camera!r} is not a camera with depth ({sorted(ep.cameras)})")
    poses, _ = overridden_extrinsics(cfg, ep)
    frames = ep.cameras[camera]
    try:
        return table_frame(table_points(frames.depth[0], frames.K[0], poses[camera][0], roi), roi_frame(roi))
    except ValueError as err:
        raise ValueError(f"{where}, frame 0, camera {camera!r}: {err}") from None


def dataset_roi(cfg: DictConfig, first: Episode | None) -> tuple[dict | None, str]:
    """The RoI (world frame) and where it came from: configured, or suggested from the first episode."""
    roi = cfg.bev.get("roi")
    if roi is not None and roi != "suggest":
        return OmegaConf.to_container(roi, resolve=True), "configured"
    if roi is None and cfg.bev.frame != "roi_bottom_center":
        return None, "none"
    # One camera, the ICP reference: the others may still be misaligned at this point.
    static = [name for name, cam in first.cameras.items() if cam.depth is not None and cam.is_static()]
    reference = cfg.alignment.icp.get("reference") or (static[0] if static else None)
    if reference is None or first.cameras[reference].depth is None:
        raise ValueError(
            f"dataset '{cfg.name}': an RoI can only be suggested from a static camera with depth; set bev.roi"
        )
    poses, _ = overridden_extrinsics(cfg, first)
    cam = first.cameras[reference]
    roi = suggest_roi(cloud_in_bev([cam.depth[0]], cam.K[0], poses[reference][0]))
    return roi, f"suggested from camera '{reference}' in episode {first.index} (RANSAC table plane)"


def configured_bev_frame(cfg: DictConfig) -> dict | None:
    """The aligned store's BEV frame record (``info.bev``) from the config alone, where it does not depend on the
    data (a configured RoI, or a frame that needs none); None where the RoI is suggested from the first episode."""
    roi = cfg.bev.get("roi")
    if roi == "suggest" or (roi is None and cfg.bev.frame == "roi_bottom_center"):
        return None
    roi, roi_origin = dataset_roi(cfg, None)
    return bev_record(cfg, roi, roi_origin)


def bev_record(cfg: DictConfig, roi: dict | None, roi_origin: str) -> dict:
    """The aligned store's BEV frame record (``info.bev``): what evaluation rebuilds each episode's frame from."""
    record = {"frame": cfg.bev.frame, "roi": roi, "roi_origin": roi_origin}
    if cfg.bev.frame == "table":
        record["table_camera"] = str(cfg.bev.table_camera)
    return record


def overridden_extrinsics(cfg: DictConfig, ep: Episode) -> tuple[dict[str, np.ndarray], dict]:
    """Camera poses ``T_world_cam`` (T, 4, 4) after the manual overrides, and a record of what was applied.

    An override is an absolute ``{T_world_cam: 4x4}``, or a nudge ``{translation, rotation_deg}`` that
    turns the camera about its own centre (xyz Euler angles about the world axes) and then moves it
    along the world axes, the way one drags a camera in a 3D viewer.
    """
    poses, applied = {}, {}
    for cam, frames in ep.cameras.items():
        override = camera_settings(cfg, cam).get("extrinsic_override")
        if not override:
            poses[cam] = frames.T_ref_cam
            continue
        if override.get("T_world_cam") is not None:
            T_new = np.asarray(override.T_world_cam, np.float64)
            poses[cam] = np.broadcast_to(T_new, frames.T_ref_cam.shape).copy()
            applied[cam] = {"T_world_cam": T_new.tolist()}
        else:
            R = Rotation.from_euler("xyz", list(override.get("rotation_deg", [0, 0, 0])), degrees=True).as_matrix()
            t = np.asarray(override.get("translation", [0, 0, 0]), np.float64)
            T = frames.T_ref_cam.copy()
            T[:, :3, :3] = R @ T[:, :3, :3]
            T[:, :3, 3] += t
            poses[cam] = T
            applied[cam] = {"rotation_deg": list(override.get("rotation_deg", [0, 0, 0])), "translation": t.tolist()}
    return poses, applied


def tcp_in_bev(
    robot: Robot, ep: Episode, T_bev_world: np.ndarray, settings: dict | None = None, where: str = ""
) -> tuple[np.ndarray, dict]:
    """(T, A, 7) TCP poses in the BEV frame from FK, and the offset to the dataset's own EE field. The FK TCP
    and that offset pass the plausibility checks of ``settings`` (``dexbev.data.plausibility``)."""
    settings = settings or check_settings(None)
    where = where or f"episode {ep.index}"
    T_bev_base = T_bev_world @ ep.T_ref_base
    report = {}
    if ep.joint_positions is not None:
        fk = robot.fk(ep.joint_positions)
        T_base_tcp = np.stack([fk[arm] for arm in robot.arms], axis=1)
        check_tcp(robot, T_base_tcp, where, settings)
        if ep.tcp_pose is not None:
            T_ds = poses_to_transforms(ep.tcp_pose, f"episode {ep.index} dataset tcp_pose")
            dp = np.linalg.norm(T_ds[..., :3, 3] - T_base_tcp[..., :3, 3], axis=-1)
            check_ee_near_fk(dp.max(axis=1), where, settings)
            R_err = np.swapaxes(T_ds[..., :3, :3], -1, -2) @ T_base_tcp[..., :3, :3]
            angle = np.rad2deg(Rotation.from_matrix(R_err.reshape(-1, 3, 3)).magnitude()).reshape(dp.shape)
            report = {
                "position_mean_m": float(dp.mean()),
                "position_max_m": float(dp.max()),
                "rotation_mean_deg": float(angle.mean()),
                "rotation_max_deg": float(angle.max()),
                "source": "fk",
            }
        else:
            report = {"source": "fk"}
    elif ep.tcp_pose is not None:
        T_base_tcp = poses_to_transforms(ep.tcp_pose)
        report = {"source": "dataset ee field (no joint positions)"}
    else:
        raise ValueError(f"episode {ep.index}: neither joint positions nor an EE pose; the TCP is unknown")
    return transforms_to_poses(T_bev_base[:, None] @ T_base_tcp), report


def align(cfg: DictConfig, raw: EpisodeStore, out_root: str | Path, progress: bool = True) -> EpisodeStore:
    """Align every episode of ``raw``; returns the committed aligned store at ``out_root``."""
    check_dataset_config(cfg)
    done = committed_store(out_root, aligned_hash(cfg, raw.info.config_hash))
    if done is not None:
        return done
    robot = robot_from_config(cfg.robot, f"dataset '{cfg.name}' robot")
    first = raw.read(0)
    roi, roi_origin = dataset_roi(cfg, first)
    depth_mode = cfg.alignment.depth.missing
    missing_depth = [c for c, spec in raw.info.cameras.items() if not spec["depth"]]
    estimator = None
    if missing_depth and depth_mode == "estimator":
        estimator = load_depth_estimator(cfg.alignment.depth.estimator)
    elif depth_mode not in ("none", "sim_replay", "estimator"):
        raise ValueError(
            f"dataset '{cfg.name}': alignment.depth.missing must be none, sim_replay or estimator, got {depth_mode!r}"
        )
    cameras = {}
    for cam, spec in raw.info.cameras.items():
        filled = not spec["depth"] and depth_mode != "none"
        cameras[cam] = {
            **spec,
            "depth": spec["depth"] or filled,
            "depth_source": spec["depth_source"] if not filled else depth_mode,
        }
    # Every aligned episode has a TCP (FK, else the dataset's EE field) and a base pose in the BEV frame,
    # whatever the raw store had.
    info = DatasetInfo(
        **{
            **raw.info.to_dict(),
            "stage": "aligned",
            "cameras": cameras,
            "episodes": [],
            "config_hash": aligned_hash(cfg, raw.info.config_hash),
            "provenance": {},
            "has_tcp_pose": True,
            "has_base": True,
        }
    )
    info.bev = bev_record(cfg, roi, roi_origin)
    writer = StoreWriter(out_root, info)
    for i in progress_bar(range(len(raw)), desc=f"align {cfg.name}", unit="episode", disable=not progress):
        index = raw.info.episodes[i]["index"]
        if writer.done(index):
            continue
        ep = first if i == 0 else raw.read(i)
        writer.write(align_episode(cfg, robot, ep, roi, estimator, missing_depth))
    return writer.commit(summarise)


def align_episode(cfg, robot, ep: Episode, roi, estimator, missing_depth: list[str]) -> Episode:
    if ep.T_ref_base is None:  # a source without a base pose: the base is the world origin
        ep.T_ref_base = np.broadcast_to(np.eye(4), (ep.n_frames, 4, 4)).copy()
    T_world_bev = episode_bev_frame(cfg, ep, roi)
    T_bev_world = invert_transform(T_world_bev)
    T_world_cam, overrides = overridden_extrinsics(cfg, ep)
    depth, depth_record = _fill_depth(cfg, ep, estimator, missing_depth)
    tcp, tcp_report = tcp_in_bev(
        robot, ep, T_bev_world, check_settings(cfg), f"dataset '{cfg.name}' episode {ep.index}"
    )
    limit = cfg.alignment.get("tcp", {}).get("max_offset_m")
    if limit is not None and tcp_report.get("position_max_m", 0.0) > float(limit):
        raise ValueError(
            f"dataset '{cfg.name}' episode {ep.index}: FK and the dataset's EE field disagree by up to "
            f"{tcp_report['position_max_m'] * 1000:.1f} mm ({tcp_report['rotation_max_deg']:.2f} deg), over "
            f"alignment.tcp.max_offset_m = {float(limit) * 1000:g} mm; check the robot model, its TCP offset and the "
            "joint mapping"
        )
    cameras = {
        name: CameraFrames(c.rgb, depth.get(name, c.depth), c.K, T_bev_world @ T_world_cam[name])
        for name, c in ep.cameras.items()
    }
    icp = _icp(cfg, cameras, roi, T_world_bev)
    for cam, result in icp.items():
        cameras[cam].T_ref_cam = np.asarray(result["T_correction"]) @ cameras[cam].T_ref_cam
    spatial = Episode(
        index=ep.index,
        timestamps=ep.timestamps,
        tasks=ep.tasks,
        gripper=ep.gripper,
        cameras=cameras,
        joint_positions=ep.joint_positions,
        tcp_pose=tcp,
        T_ref_base=T_bev_world @ ep.T_ref_base,
        action=ep.action,
        object_pose=None
        if ep.object_pose is None
        else transforms_to_poses(T_bev_world @ poses_to_transforms(ep.object_pose)),
        meta=dict(ep.meta),
    )
    aligned, stats = align_timeline(spatial, cfg.temporal, int(cfg.cache.chunk_steps), float(cfg.cache.chunk_spacing_s))
    aligned.meta.update(
        {
            "T_world_bev": T_world_bev.tolist(),
            "tcp_offset": tcp_report,
            "icp": icp,
            "extrinsic_overrides": overrides,
            "depth": depth_record,
            "temporal": {k: v for k, v in stats.items() if not k.startswith("chunk_lengths")},
            "chunk_lengths": {
                "before": stats["chunk_lengths_before"].tolist(),
                "after": stats["chunk_lengths_after"].tolist(),
            },
        }
    )
    return aligned.validate(f"aligned {cfg.name}")


def _fill_depth(cfg, ep: Episode, estimator, missing: list[str]) -> tuple[dict[str, np.ndarray], dict]:
    """Depth for the views without it (camera -> (T, H, W) metres), and a record of how it was made."""
    mode = cfg.alignment.depth.missing
    if not missing or mode == "none":
        return {}, {}
    if mode == "sim_replay":
        depth, drift = replay_depth(ep, missing)
        return depth, {"mode": "sim_replay", "cameras": missing, "joint_drift_rad": drift}
    depth = {cam: estimator.predict_batch(ep.cameras[cam].rgb, ep.cameras[cam].K).astype(np.float32) for cam in missing}
    return depth, {"mode": "estimator", "cameras": missing, "class": str(cfg.alignment.depth.estimator["class"])}


def _icp(cfg, cameras: dict[str, CameraFrames], roi, T_world_bev) -> dict:
    icp_cfg = cfg.alignment.icp
    if not icp_cfg.enabled:
        return {}
    static = [c for c, f in cameras.items() if f.depth is not None and f.is_static()]
    reference = icp_cfg.reference or (static[0] if static else None)
    targets = list(icp_cfg.cameras) if icp_cfg.cameras is not None else [c for c in static if c != reference]
    targets = [c for c in targets if camera_settings(cfg, c).get("icp", True)]
    if reference is None or not targets:
        return {}
    frames = list(icp_cfg.frames)
    views = {
        c: ([cameras[c].depth[f] for f in frames], cameras[c].K[frames[0]], cameras[c].T_ref_cam[frames[0]])
        for c in [reference, *targets]
    }
    box = None
    if icp_cfg.crop_to_roi:
        box = roi_box_in_bev(roi, T_world_bev) if roi else bev_square_box(cfg.bev)
    return {c: r.to_dict() for c, r in refine_extrinsics(views, reference, targets, icp_cfg, box).items()}


def summarise(entries: list[dict]) -> dict:
    """Dataset-level alignment statistics from the episodes' records."""
    eps = [e["meta"] for e in entries]
    before = np.concatenate([m["chunk_lengths"]["before"] for m in eps])
    after = np.concatenate([m["chunk_lengths"]["after"] for m in eps])
    icp: dict[str, list] = {}
    for m in eps:
        for cam, r in m["icp"].items():
            icp.setdefault(cam, []).append(r)
    tcp = [m["tcp_offset"] for m in eps if "position_max_m" in m["tcp_offset"]]
    return {
        "temporal": {
            "chunk_cv_before": coefficient_of_variation(before),
            "chunk_cv_after": coefficient_of_variation(after),
            "duration_before_s": float(sum(m["temporal"]["duration_before_s"] for m in eps)),
            "duration_after_s": float(sum(m["temporal"]["duration_after_s"] for m in eps)),
            "frames_dropped": int(sum(m["temporal"]["frames_dropped"] for m in eps)),
        },
        "icp": {cam: _icp_summary(rs) for cam, rs in icp.items()},
        "tcp_offset": {
            "position_max_m": float(max(t["position_max_m"] for t in tcp)),
            "rotation_max_deg": float(max(t["rotation_max_deg"] for t in tcp)),
        }
        if tcp
        else {},
        "extrinsic_overrides": sorted({cam for m in eps for cam in m["extrinsic_overrides"]}),
        "warnings": [w for m in eps for w in m.get("warnings", [])],
    }


def _icp_summary(results: list[dict]) -> dict:
    applied = [r for r in results if r["applied"]]
    return {
        "episodes": len(results),
        "applied": len(applied),
        "fitness_before_mean": float(np.mean([r["fitness_before"] for r in results])),
        "fitness_after_mean": float(np.mean([r["fitness_after"] for r in results])),
        "rmse_after_mean_m": float(np.mean([r["rmse_after"] for r in results])),
        "correction_max_m": float(max((r["translation_m"] for r in applied), default=0.0)),
        "correction_max_deg": float(max((r["rotation_deg"] for r in applied), default=0.0)),
    }
