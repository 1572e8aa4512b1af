"""The alignment inspector (the paper's 3D alignment GUI): a Rerun recording and a PNG preview per dataset.

The recording (``<out>/<dataset>.rrd``, open it with ``rerun <file>``) holds, in the BEV frame and
on a ``frame`` timeline: every camera's coloured point cloud, its frustum (pinhole) with its image,
the TCP frames and trajectories, the RoI box and the BEV image. A misaligned camera shows as a
cloud that does not overlap the others; correct it with ``cameras.<name>.extrinsic_override``
in the dataset config (a nudge ``{translation: [x, y, z], rotation_deg: [rx, ry, rz]}``: turn the camera
about its own centre, then move it, both along the world axes; or an absolute ``T_world_cam``), rerun the
aligned stage and the inspector, and look again. The override is recorded in the aligned store's provenance
and named in the recording.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from dexbev.data.store import EpisodeStore
from dexbev.geometry import BevGrid, CameraView, aligned_vertex_map, bev_from_views
from dexbev.geometry.se3 import invert_transform, transform_points
from dexbev.io import atomic_path


def _grid(cfg: DictConfig) -> BevGrid:
    return BevGrid.from_config(cfg.bev)


def _views(ep, f: int) -> list[CameraView]:
    return [
        CameraView(c.rgb[f], c.depth[f], c.K[f], c.T_ref_cam[f], n)
        for n, c in ep.cameras.items()
        if c.depth is not None
    ]


def _roi_box(store: EpisodeStore, T_world_bev: np.ndarray):
    roi = store.info.bev.get("roi")
    if not roi:
        return None
    c = transform_points(invert_transform(T_world_bev), np.asarray(roi["center"], np.float64))
    heading = np.rad2deg(np.arctan2(T_world_bev[1, 0], T_world_bev[0, 0]))  # both frames are z-up: yaws subtract
    return c, np.asarray(roi["size"], np.float64) / 2.0, float(roi.get("yaw_deg", 0.0) or 0.0) - heading


def write_inspection(
    cfg: DictConfig,
    store: EpisodeStore,
    out_dir: str | Path,
    episode: int = 0,
    frame_stride: int = 5,
    max_points: int = 20000,
) -> dict:
    """Write ``<name>.rrd`` and ``<name>_preview.png`` for one episode of an aligned store."""
    import rerun as rr

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ep = store.read(episode)
    recording = out_dir / f"{store.info.name}.rrd"
    with atomic_path(recording) as tmp:
        rec = rr.RecordingStream("dexbev-alignment", recording_id=f"{store.info.name}-{store.info.config_hash}")
        rec.save(str(tmp))  # the file sink first, so nothing is buffered in memory
        _log_episode(rec, cfg, store, ep, frame_stride, max_points)
        rec.flush()
        rec.disconnect()
    roi = _roi_box(store, np.asarray(ep.meta["T_world_bev"]))
    preview = write_preview(cfg, store, ep, out_dir / f"{store.info.name}_preview.png", roi)
    return {
        "recording": str(recording),
        "preview": str(preview),
        "episode": int(ep.index),
        "overrides": ep.meta.get("extrinsic_overrides", {}),
    }


def _log_episode(rec, cfg: DictConfig, store: EpisodeStore, ep, frame_stride: int, max_points: int) -> None:
    import rerun as rr

    T_world_bev = np.asarray(ep.meta["T_world_bev"])
    overrides = ep.meta.get("extrinsic_overrides", {})
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    roi = _roi_box(store, T_world_bev)
    if roi is not None:
        c, half, yaw = roi
        rec.log(
            "world/roi",
            rr.Boxes3D(
                centers=[c],
                half_sizes=[half],
                rotation_axis_angles=[rr.RotationAxisAngle([0, 0, 1], degrees=yaw)],
                labels=["RoI"],
            ),
            static=True,
        )
    notes = [f"dataset {store.info.name}, episode {ep.index}, BEV frame: {store.info.bev.get('frame')}"]
    for cam, o in overrides.items():
        notes.append(f"camera {cam}: manual extrinsic override {o}")
    for cam, r in ep.meta.get("icp", {}).items():
        notes.append(
            f"camera {cam}: ICP fitness {r['fitness_before']:.3f} -> {r['fitness_after']:.3f}, "
            f"applied={r['applied']} ({r['translation_m'] * 1e3:.1f} mm, {r['rotation_deg']:.2f} deg)"
        )
    rec.log("notes", rr.TextDocument("\n\n".join(notes), media_type="text/markdown"), static=True)
    tcp = ep.tcp_pose
    arms = store.info.arms
    for a, arm in enumerate(arms):
        rec.log(f"world/tcp_trajectory/{arm}", rr.LineStrips3D([tcp[:, a, :3]], radii=0.003), static=True)
    grid = _grid(cfg)
    rng = np.random.default_rng(0)
    for f in range(0, ep.n_frames, frame_stride):
        rec.set_time("frame", sequence=int(f))
        for a, arm in enumerate(arms):
            rec.log(
                f"world/tcp/{arm}",
                rr.Transform3D(
                    translation=tcp[f, a, :3], quaternion=rr.Quaternion(xyzw=tcp[f, a, 3:]), axis_length=0.08
                ),
            )
        for name, c in ep.cameras.items():
            T = c.T_ref_cam[f]
            h, w = c.size
            rec.log(f"world/cameras/{name}", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            rec.log(
                f"world/cameras/{name}",
                rr.Pinhole(
                    image_from_camera=c.K[f],
                    width=w,
                    height=h,
                    camera_xyz=rr.ViewCoordinates.RDF,
                    image_plane_distance=0.1,
                ),
            )
            rec.log(f"world/cameras/{name}/image", rr.Image(c.rgb[f]))
            if c.depth is not None:
                pts = aligned_vertex_map(c.depth[f], c.K[f], T).reshape(-1, 3)
                cols = c.rgb[f].reshape(-1, 3)
                ok = np.isfinite(pts).all(axis=1)
                pts, cols = pts[ok], cols[ok]
                if len(pts) > max_points:
                    keep = rng.choice(len(pts), max_points, replace=False)
                    pts, cols = pts[keep], cols[keep]
                rec.log(f"world/points/{name}", rr.Points3D(pts, colors=cols, radii=0.002))
        views = _views(ep, f)
        if views:
            rec.log("bev", rr.Image(bev_from_views(views, grid).rgb))


def write_preview(cfg: DictConfig, store: EpisodeStore, ep, path: Path, roi) -> Path:
    """Top view (the BEV image with cameras and TCP paths) and side view (x-z cloud) of the first frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = _grid(cfg)
    views = _views(ep, 0)
    half = grid.extent / 2
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 5.2))
    if views:
        top.imshow(bev_from_views(views, grid).rgb, extent=(-half, half, -half, half))
    colors = plt.cm.tab10.colors
    for a, arm in enumerate(store.info.arms):
        p = ep.tcp_pose[:, a, :3]
        top.plot(p[:, 0], p[:, 1], "-", color=colors[a], lw=1.5, label=f"TCP {arm}")
        side.plot(p[:, 0], p[:, 2], "-", color=colors[a], lw=1.5)
    for k, (name, c) in enumerate(ep.cameras.items()):
        T = c.T_ref_cam[0]
        o, z = T[:3, 3], T[:3, 2]
        col = colors[(k + 2) % 10]
        for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
            ax.plot(o[i], o[j], "^", color=col, ms=8)
            ax.annotate(
                "",
                xy=(o[i] + 0.15 * z[i], o[j] + 0.15 * z[j]),
                xytext=(o[i], o[j]),
                arrowprops={"arrowstyle": "->", "color": col},
            )
        top.plot(
            [],
            [],
            "^",
            color=col,
            label=f"camera {name}" + (" (override)" if name in ep.meta.get("extrinsic_overrides", {}) else ""),
        )
        if c.depth is not None:
            pts = aligned_vertex_map(c.depth[0], c.K[0], T).reshape(-1, 3)
            ok = np.isfinite(pts).all(axis=1) & (np.abs(pts[:, :2]).max(axis=1) < half)
            ok &= (pts[:, 2] >= grid.z_min) & (pts[:, 2] < grid.z_max)
            side.scatter(pts[ok, 0][::7], pts[ok, 2][::7], s=0.3, c=c.rgb[0].reshape(-1, 3)[ok][::7] / 255.0)
    if roi is not None:
        c, h, _ = roi
        top.add_patch(plt.Rectangle((c[0] - h[0], c[1] - h[1]), 2 * h[0], 2 * h[1], fill=False, ec="orange", lw=1.5))
        side.add_patch(plt.Rectangle((c[0] - h[0], c[2] - h[2]), 2 * h[0], 2 * h[2], fill=False, ec="orange", lw=1.5))
    top.set(
        xlim=(-half, half), ylim=(-half, half), xlabel="x (m)", ylabel="y (m)", title="top: BEV image, cameras, TCP"
    )
    side.set(xlabel="x (m)", ylabel="z (m)", title="side: clouds (x-z), cameras, TCP", aspect="equal")
    top.legend(loc="lower left", fontsize=7)
    fig.suptitle(f"{store.info.name} episode {ep.index}: alignment in the BEV frame ({store.info.bev.get('frame')})")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path
