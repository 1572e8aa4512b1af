"""The raw stage: a dataset config's source read into a canonical episode store.

``ingest(cfg, out_root, work_dir)`` picks the source (``source.type``: lerobot, mcap or sim),
converts integer depth with the camera's ``depth_scale``, applies calibration files (converted to
OpenCV, lenses undistorted), validates every episode and writes the store atomically. A rerun with
the same config resumes after the last episode written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from dexbev.data.calibration import Calibration, load_calibration, undistort_frames
from dexbev.data.checks import check_dataset_config
from dexbev.data.episode import Episode, depth_warnings
from dexbev.data.plausibility import check_fps, check_gripper_direction, check_settings
from dexbev.data.sources.hf_scratch import scratch_hf_cache
from dexbev.data.stages import camera_settings, raw_hash, split_shards
from dexbev.data.store import DatasetInfo, EpisodeStore, StoreWriter, committed_store
from dexbev.geometry.se3 import poses_to_transforms
from dexbev.names import check_name
from dexbev.progress import progress_bar
from dexbev.robots import Robot, robot_from_config

#: Depth beyond this is no sensor's reading (a corrupt log, a wrong scale): it is made a hole.
MAX_DEPTH_M = 1000.0


def make_source(cfg: DictConfig, robot: Robot, work_dir: Path):
    kind = cfg.source.get("type")
    # Lazy: each source pulls its own heavy stack (lerobot and torch, mcap, robosuite); a dataset loads one.
    if kind == "lerobot":
        from dexbev.data.sources.lerobot import LeRobotSource

        return LeRobotSource(cfg.source, robot)
    if kind == "sim":
        from dexbev.data.sources.sim import sim_source

        return sim_source(cfg.source, robot, _sources_dir(work_dir), cfg.name)
    if kind == "mcap":
        from dexbev.data.sources.mcap import McapSource

        return McapSource(cfg.source, robot)
    raise ValueError(f"dataset '{cfg.name}': source.type must be lerobot, mcap or sim, got {kind!r}")


def ingest(cfg: DictConfig, out_root: str | Path, work_dir: str | Path, progress: bool = True) -> EpisodeStore:
    """Read the dataset's source into a raw store at ``out_root``; returns the committed store."""
    key = _raw_key(cfg)
    done = committed_store(out_root, key)
    if done is not None:
        return done
    with scratch_hf_cache(Path(work_dir)):  # LeRobot sources' Arrow copies go when the store is written
        raw = _RawWrite(cfg, key, out_root, work_dir)
        raw.write(raw.pending(), progress)
        return raw.writer.commit(summarise_warnings)


# The raw stage in shards (the graph's steps, run by Dagster's executor: assets/raw_episodes.py): generation's seeds,
# then the source's episodes, each shard a process of its own writing into the same partial store; a shard already
# done is skipped, so a rerun after a crash does only what is left.


def generation_shards(
    cfg: DictConfig, out_root: str | Path, work_dir: str | Path, shard_episodes: int
) -> list[list[int]]:
    """The seeds a sim source's generator still has to simulate, ``shard_episodes`` to a shard (none for other
    sources, or when the raw store or the generated dataset is current)."""
    if cfg.source.get("type") != "sim" or committed_store(out_root, _raw_key(cfg)) is not None:
        return []
    from dexbev.data.sources.sim import pending_seeds

    return split_shards(pending_seeds(cfg.source, _robot_name(cfg), _sources_dir(work_dir), cfg.name), shard_episodes)


def simulate_shard(cfg: DictConfig, work_dir: str | Path, seeds: list[int], progress: bool = True) -> int:
    """Simulate ``seeds`` of a sim source (one shard of ``generation_shards``); returns how many were simulated."""
    from dexbev.data.sources.sim import simulate_seeds

    return simulate_seeds(cfg.source, _robot_name(cfg), _sources_dir(work_dir), cfg.name, seeds, progress)


def raw_shards(cfg: DictConfig, out_root: str | Path, work_dir: str | Path, shard_episodes: int) -> list[list[int]]:
    """The source episodes still to ingest, ``shard_episodes`` to a shard (none when the store is committed). It opens
    the source (a sim source's dataset is written here from its simulated seeds) and the partial store the shards
    write into, clearing what a killed run left."""
    key = _raw_key(cfg)
    if committed_store(out_root, key) is not None:
        return []
    with scratch_hf_cache(Path(work_dir)):
        return split_shards(_RawWrite(cfg, key, out_root, work_dir).pending(), shard_episodes)


def ingest_shard(
    cfg: DictConfig, out_root: str | Path, work_dir: str | Path, indices: list[int], progress: bool = True
) -> int:
    """Ingest the source's episodes ``indices`` (one shard of ``raw_shards``) into the partial store; returns how many
    were written (those a previous run wrote are skipped)."""
    with scratch_hf_cache(Path(work_dir)):
        return _RawWrite(cfg, _raw_key(cfg), out_root, work_dir, shard=True).write(indices, progress)


def commit_raw(cfg: DictConfig, out_root: str | Path, work_dir: str | Path) -> EpisodeStore:
    """Commit the raw store its shards wrote; an episode no shard wrote is an error naming it."""
    key = _raw_key(cfg)
    done = committed_store(out_root, key)
    if done is not None:
        return done
    with scratch_hf_cache(Path(work_dir)):
        raw = _RawWrite(cfg, key, out_root, work_dir, shard=True)
        missing = raw.pending()
        if missing:
            raise RuntimeError(
                f"dataset '{cfg.name}': source episodes {missing[:10]}{' ...' if len(missing) > 10 else ''} were not "
                f"ingested into {raw.writer.partial} (run their shards, or the raw stage again)"
            )
        return raw.writer.commit(summarise_warnings)


def _raw_key(cfg: DictConfig) -> str:
    check_name(cfg.name, "dataset")
    check_dataset_config(cfg)
    owner = cfg.source.get("demos_of")
    if owner:
        raise ValueError(
            f"dataset '{cfg.name}' reads {owner}'s raw and aligned stores (source.demos_of): ingest "
            f"dexbev.data.stages.stores_config(cfg), which writes {owner}'s"
        )
    return raw_hash(cfg)


def _robot_name(cfg: DictConfig) -> str:
    return str(cfg.robot.name)


def _sources_dir(work_dir: str | Path) -> Path:
    return Path(work_dir) / "sources"


class _RawWrite:
    """The source opened, and the raw store's writer: what every episode of the stage is read with and written to."""

    def __init__(self, cfg: DictConfig, key: str, out_root: str | Path, work_dir: str | Path, shard: bool = False):
        self.cfg = cfg
        self.robot = robot = robot_from_config(cfg.robot, f"dataset '{cfg.name}' robot")
        robot.model  # noqa: B018  a robot config naming joints its model lacks is reported as such, not blamed on the data
        self.source = source = make_source(cfg, robot, Path(work_dir))
        specs = source.camera_specs()
        self.calibrations = {
            **(source.calibrations() if hasattr(source, "calibrations") else {}),
            **_calibrations(cfg, specs),
        }
        self.depth_scale = {cam: float(camera_settings(cfg, cam).get("depth_scale", 1.0)) for cam in specs}
        self.mounts = {cam: _mount(cfg, cam, robot) for cam in specs}
        self.checks = check_settings(cfg)
        if hasattr(source, "grippers"):
            check_gripper_direction(source.grippers, robot, source.joint_map, source.location, self.checks)
        self.plausible = tuple(cfg.alignment.depth.plausible_m) if cfg.get("alignment") else (0.01, 20.0)
        self.writer = StoreWriter(out_root, self._info(key, robot, specs), shard=shard)

    def _info(self, key: str, robot: Robot, specs: dict) -> DatasetInfo:
        cfg, source = self.cfg, self.source
        cameras = {}
        for cam, spec in specs.items():
            calib = self.calibrations.get(cam)
            cameras[cam] = {
                **spec,
                "depth_source": "sensor" if spec["depth"] else "none",
                "depth_scale": self.depth_scale[cam],
                "calibration": calib.provenance
                if calib
                else {"format": "per-frame dataset fields", "source": source.location},
                "undistorted": bool(calib and calib.distorted),
                "mount": self.mounts[cam],
            }
        facts = source.describe()
        return DatasetInfo(
            name=cfg.name,
            stage="raw",
            robot=robot.name,
            arms=robot.arm_names,
            fps=source.fps,
            cameras=cameras,
            source={"type": cfg.source.type, "location": source.location},
            config_hash=key,
            joint_names=facts["joint_names"],
            action_dim=facts["action_dim"],
            has_tcp_pose=facts["has_tcp_pose"],
            has_base=facts["has_base"],
            objects=facts.get("objects", []),
            depth_scale=self.depth_scale,
        )

    def pending(self) -> list[int]:
        """The source's episodes not yet in the partial store."""
        return [i for i in self.source.episode_indices() if not self.writer.done(i)]

    def write(self, indices: list[int], progress: bool) -> int:
        source, written = self.source, 0
        for index in progress_bar(indices, desc=f"ingest {self.cfg.name}", unit="episode", disable=not progress):
            if self.writer.done(index):
                continue
            ep = source.read(index)
            check_fps(ep.timestamps, source.fps, f"{source.location} episode {index}", self.checks)
            _to_metres(ep, self.depth_scale, source.location)
            _apply_calibration(ep, self.calibrations, self.mounts, self.robot, source.location)
            ep.meta["warnings"] = _mask_invalid_depth(ep, source.location) + _log_warnings(ep, source.location)
            ep.validate(source.location, self.plausible)
            self.writer.write(ep)
            written += 1
        return written


def summarise_warnings(entries: list[dict]) -> dict:
    """The raw store's provenance: every episode's recorded warnings, in episode order."""
    return {"warnings": [w for e in entries for w in e["meta"].get("warnings", [])]}


def _mask_invalid_depth(ep: Episode, location: str) -> list[str]:
    """Negative and absurd (over ``MAX_DEPTH_M``, e.g. a corrupt log) depth becomes a hole (NaN); each
    such camera, and frames left without any valid depth, are recorded as warnings."""
    warnings = []
    for cam, frames in ep.cameras.items():
        if frames.depth is None:
            continue
        where = f"{location} episode {ep.index} camera '{cam}'"
        warnings += depth_warnings(frames.depth, where)
        absurd = frames.depth > MAX_DEPTH_M
        if absurd.any():
            f = int(np.flatnonzero(absurd.reshape(len(absurd), -1).any(axis=1))[0])
            warnings.append(
                f"{where}: {int(absurd.sum())} depth values over {MAX_DEPTH_M:g} m "
                f"(max {float(frames.depth[absurd].max()):.3g} m, "
                f"first in frame {f}) are corrupt and were made holes"
            )
        bad = absurd | (frames.depth < 0)
        if bad.any():
            frames.depth = np.where(bad, np.float32(np.nan), frames.depth)
    return warnings


def _log_warnings(ep: Episode, location: str) -> list[str]:
    t = ep.meta.get("truncated")
    if not t:
        return []
    state = "corrupt (CRC mismatch)" if t.get("corrupt") else "truncated"
    return [
        f"{ep.meta.get('file', location)} episode {ep.index}: log {state}; kept {t['messages']} messages from "
        f"{t['bytes_read']} of {t['file_size']} bytes"
    ]


def _calibrations(cfg: DictConfig, specs: dict) -> dict[str, Calibration]:
    out = {}
    for cam in specs:
        settings = camera_settings(cfg, cam)
        if settings.get("calibration"):
            calib = load_calibration(settings.calibration, settings.get("convention"))
            calib.check_size(specs[cam]["height"], specs[cam]["width"], f"dataset '{cfg.name}' camera '{cam}'")
            out[cam] = calib
    unknown = set(cfg.get("cameras") or {}) - set(specs)
    if unknown:
        raise ValueError(
            f"dataset '{cfg.name}': `cameras` configures {sorted(unknown)}, which the source does not have "
            f"(it has {sorted(specs)})"
        )
    return out


def _to_metres(ep: Episode, depth_scale: dict, location: str) -> None:
    for cam, frames in ep.cameras.items():
        if frames.depth is None:
            continue
        if np.issubdtype(frames.depth.dtype, np.integer):
            if depth_scale[cam] == 1.0:
                raise ValueError(
                    f"{location} episode {ep.index} camera '{cam}': depth is {frames.depth.dtype}; set "
                    f"cameras.{cam}.depth_scale (e.g. 0.001 for millimetres) so the unit is explicit"
                )
            frames.depth = frames.depth.astype(np.float32) * np.float32(depth_scale[cam])
        elif depth_scale[cam] != 1.0:
            frames.depth = frames.depth.astype(np.float32) * np.float32(depth_scale[cam])
        else:
            frames.depth = frames.depth.astype(np.float32, copy=False)


def _mount(cfg: DictConfig, camera: str, robot: Robot) -> str:
    """Where a calibration file's extrinsics are expressed: world, base, or tcp[:<arm>] (a wrist camera)."""
    mount = str(camera_settings(cfg, camera).get("mount", "world"))
    kind, _, arm = mount.partition(":")
    if kind not in ("world", "base", "tcp") or (arm and arm not in robot.arms):
        raise ValueError(
            f"dataset '{cfg.name}' camera '{camera}': mount must be world, base or tcp[:<arm>] "
            f"(arms {robot.arm_names}), got {mount!r}"
        )
    return f"tcp:{arm or robot.arm_names[0]}" if kind == "tcp" else kind


def _T_world_mount(ep: Episode, mount: str, robot: Robot) -> np.ndarray:
    """(T, 4, 4) pose of a camera mount in the world frame: the base, or an arm's TCP (FK, else the EE field)."""

    if mount == "world":
        return np.broadcast_to(np.eye(4), (ep.n_frames, 4, 4))
    base = ep.T_ref_base if ep.T_ref_base is not None else np.broadcast_to(np.eye(4), (ep.n_frames, 4, 4))
    if mount == "base":
        return base
    arm = mount.split(":", 1)[1]
    if ep.joint_positions is not None:
        T_base_tcp = robot.fk(ep.joint_positions)[arm]
    elif ep.tcp_pose is not None:
        T_base_tcp = poses_to_transforms(ep.tcp_pose[:, robot.arm_names.index(arm)])
    else:
        raise ValueError(f"episode {ep.index}: a camera mounted on the TCP needs joint positions or an EE pose")
    return base @ T_base_tcp


def _apply_calibration(
    ep: Episode, calibrations: dict[str, Calibration], mounts: dict[str, str], robot: Robot, location: str
) -> None:
    for cam, frames in ep.cameras.items():
        calib = calibrations.get(cam)
        if calib is None:
            for what, arr in (("K", frames.K), ("T_world_cam", frames.T_ref_cam)):
                finite = np.isfinite(arr).reshape(len(arr), -1).all(axis=1)
                if not finite.any():
                    raise ValueError(
                        f"{location} episode {ep.index} camera '{cam}': no {what} in the data and no calibration file "
                        f"(set cameras.{cam}.calibration in the dataset config)"
                    )
                if not finite.all():  # the data has it, but some frames' values are broken
                    bad = np.flatnonzero(~finite)
                    raise ValueError(
                        f"{ep.where(int(bad[0]), location)} camera '{cam}': {what} is not finite "
                        f"({len(bad)} of {len(arr)} frames: {bad[:5].tolist()}{'...' if len(bad) > 5 else ''}):\n"
                        f"{arr[bad[0]]}"
                    )
            continue
        frames.K = np.broadcast_to(calib.K, frames.K.shape).copy()
        if calib.T_world_cam is not None:  # for a mounted camera, the file's extrinsics are T_mount_cam
            frames.T_ref_cam = _T_world_mount(ep, mounts[cam], robot) @ calib.T_world_cam
        elif not np.all(np.isfinite(frames.T_ref_cam)):
            raise ValueError(
                f"{location} episode {ep.index} camera '{cam}': calibration {calib.provenance['file']} has no "
                "extrinsics and the data has none"
            )
        if calib.distorted:
            frames.rgb, frames.depth = undistort_frames(frames.rgb, frames.depth, calib)
