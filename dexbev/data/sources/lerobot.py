"""LeRobot v3.0 dataset folders, read with lerobot's own ``LeRobotDataset`` (offline).

The dataset config maps features to meanings (``source.fields`` and ``source.cameras``):

    source:
      type: lerobot
      root: /data/libero_10            # the folder holding meta/info.json
      repo_id: null                     # default: "local/<folder name>"
      episodes: null                    # a list of episode indices, or all
      fields:
        joint_positions: observation.state   # joint vector; entries are matched to the robot's joints by name
        joint_order: null                    # positional: the vector's first entries are the model's joints in order
        tcp_pose: null                       # the dataset's own EE pose per arm, in the base frame
        tcp_pose_slice: null                 # [start, stop] of the pose entries in that feature (default: all)
        tcp_pose_format: xyz_quat_xyzw       # xyz_quat_xyzw | xyz_quat_wxyz | xyz_axis_angle | xyz_euler_xyz
        T_world_base: null                   # per-frame 4x4 base pose; null: `base_pose` (identity by default)
        action: action
        object_pose: null                    # (K, 7) privileged object poses, world frame (sim-born data)
      base_pose: null
      joint_map: {}                          # model joint <- the dataset's joint name (dexbev.data.sources.mapping)
      gripper: null                          # per arm {joint | feature, index, open, closed};
                                             # null: the model's gripper joint
      cameras:
        front: {rgb: observation.images.front, depth: null, K: null, T_world_cam: null}

A camera whose ``K`` / ``T_world_cam`` feature is null takes them from its calibration file
(``cameras.<name>.calibration`` in the dataset config).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from dexbev.data.episode import CameraFrames, Episode
from dexbev.data.sources.lerobot_frames import episode_frames
from dexbev.data.sources.mapping import check_camera_mapping, gripper_sources, joint_indices, joint_map, pick_entry
from dexbev.data.store import read_parquet

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def _declared_dtype(feature: dict, fallback: np.dtype) -> np.dtype:
    """The dtype ``meta/info.json`` declares for a feature: lerobot hands integer columns back widened (uint16 and
    int32 depth come out as int64), and the unit check should name the dataset's own type. Values are unchanged."""
    try:
        declared = np.dtype(str(feature.get("dtype")))
    except TypeError:
        return fallback
    return declared if np.issubdtype(declared, np.number) else fallback


class LeRobotSource:
    """One LeRobot v3.0 dataset folder as canonical episodes (calibration is applied by ``ingest``)."""

    def __init__(self, source: DictConfig, robot, episode_meta: dict[int, dict] | None = None):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        self.cfg = source
        self.robot = robot
        self.root = Path(str(source.root)).expanduser()
        # Names first: the sim source derives its camera names from the dataset's own features.
        check_camera_mapping(dict(source.get("cameras") or {}), str(self.root / "meta" / "info.json"), lerobot=True)
        check_lerobot_files(self.root)  # a missing, empty or corrupt file is named here, before lerobot tries the Hub
        repo_id = source.get("repo_id") or f"local/{self.root.name}"
        try:
            self.dataset = LeRobotDataset(repo_id, root=self.root, video_backend="pyav")
        except Exception as err:
            raise ValueError(f"{self.root}: lerobot could not open the dataset: {err}") from err
        self.features = self.dataset.meta.features
        self.episode_meta = episode_meta or {}
        fields = source.get("fields") or {}
        gone = sorted({"gripper", "gripper_slice", "gripper_range"} & {k for k, v in fields.items() if v is not None})
        if gone:
            raise ValueError(
                f"{self.root}: source.fields.{gone[0]} is gone; map the gripper with source.gripper "
                "({feature, index, open, closed} or {joint}, docs/data.md)"
            )
        self.fields = {
            k: fields.get(k) for k in ("joint_positions", "tcp_pose", "T_world_base", "action", "object_pose")
        }
        self.joint_map = joint_map(source, robot, str(self.root))
        self.grippers = gripper_sources(source, robot, self.joint_map, str(self.root))
        self.tcp_slice = fields.get("tcp_pose_slice")
        self.tcp_format = str(fields.get("tcp_pose_format", "xyz_quat_xyzw"))
        if self.tcp_format not in POSE_FORMATS:
            raise ValueError(
                f"{self.root}: tcp_pose_format must be one of {sorted(POSE_FORMATS)}, got {self.tcp_format!r}"
            )
        self.camera_fields = {name: dict(spec) for name, spec in (source.get("cameras") or {}).items()}
        self._check_features()
        self._joint_index = self._resolve_joints()
        eps = self.dataset.meta.episodes
        self._ranges = {
            int(e): (int(a), int(b))
            for e, a, b in zip(eps["episode_index"], eps["dataset_from_index"], eps["dataset_to_index"])
        }
        wanted = source.get("episodes")
        self._indices = sorted(self._ranges) if wanted is None else [int(i) for i in wanted]
        unknown = [i for i in self._indices if i not in self._ranges]
        if unknown:
            raise ValueError(f"{self.root}: episodes {unknown} are not in the dataset (it has {len(self._ranges)})")

    @property
    def fps(self) -> float:
        return float(self.dataset.meta.fps)

    @property
    def location(self) -> str:
        return str(self.root)

    def episode_indices(self) -> list[int]:
        return list(self._indices)

    def camera_specs(self) -> dict[str, dict]:
        specs = {}
        for name, spec in self.camera_fields.items():
            h, w = _image_hw(self.features[spec["rgb"]])
            specs[name] = {"height": int(h), "width": int(w), "depth": bool(spec.get("depth"))}
        return specs

    def describe(self) -> dict:
        return {
            "joint_names": self.robot.joint_names if self._joint_index is not None else None,
            "action_dim": int(np.prod(self.features[self.fields["action"]]["shape"]))
            if self.fields["action"]
            else None,
            "has_tcp_pose": bool(self.fields["tcp_pose"]),
            "has_base": True,
            "objects": self._object_names(),
        }

    def _object_names(self) -> list[str]:
        key = self.fields["object_pose"]
        if not key:
            return []
        names = self.features[key].get("names")
        names = names.get("objects") if isinstance(names, dict) else None
        count = int(self.features[key]["shape"][0])
        return [str(n) for n in names] if names else [f"object{i}" for i in range(count)]

    def _check_features(self):
        wanted = [v for v in self.fields.values() if v] + [g.feature for g in self.grippers if g.feature]
        for name, spec in self.camera_fields.items():
            if not spec.get("rgb"):
                raise ValueError(f"{self.root}: camera '{name}' has no rgb feature in the config")
            wanted += [v for k, v in spec.items() if k in ("rgb", "depth", "K", "T_world_cam") and v]
        missing = [f for f in wanted if f not in self.features]
        if missing:
            raise ValueError(
                f"{self.root}: features {missing} named in the dataset config are not in meta/info.json "
                f"(it has {sorted(self.features)})"
            )
        if not self.camera_fields:
            raise ValueError(f"{self.root}: the dataset config maps no cameras (source.cameras)")

    def _state_names(self, key: str) -> list[str] | None:
        names = self.features[key].get("names")
        if isinstance(names, dict):
            names = next(iter(names.values()))
        return [str(n) for n in names] if names else None

    def _resolve_joints(self) -> np.ndarray | None:
        key = self.fields["joint_positions"]
        if not key:
            return None
        wanted = self.robot.joint_names
        size = int(np.prod(self.features[key]["shape"]))
        if (self.cfg.get("fields") or {}).get("joint_order") == "positional":
            if size < len(wanted):
                raise ValueError(
                    f"{self.root}: feature {key!r} has {size} entries, fewer than the robot "
                    f"'{self.robot.name}' joints {wanted}"
                )
            return np.arange(len(wanted))
        names = self._state_names(key)
        if not names:
            raise ValueError(
                f"{self.root}: feature {key!r} has no joint names in meta/info.json; map them with "
                "source.fields.joint_order: positional if its first entries are the model's joints in order"
            )
        return joint_indices(names, self.robot, self.joint_map, f"{self.root} feature {key!r}")

    def read(self, index: int) -> Episode:
        start, stop = self._ranges[index]
        camera_keys = [spec["rgb"] for spec in self.camera_fields.values()]
        frames = episode_frames(self.dataset, start, stop, camera_keys, str(self.cfg.get("reader") or "arrow"))
        where = f"{self.root} episode {index}"

        def stack(key, dtype=np.float64):
            return frames.array(key, dtype)

        n_arms = len(self.robot.arms)
        joints = stack(self.fields["joint_positions"])[:, self._joint_index] if self._joint_index is not None else None
        gripper = np.stack([self._gripper(frames, g, a, where) for a, g in enumerate(self.grippers)], axis=1)
        tcp = None
        if self.fields["tcp_pose"]:
            raw = _sliced(stack(self.fields["tcp_pose"]).reshape(len(frames), -1), self.tcp_slice)
            tcp = pose7(raw.reshape(len(frames), n_arms, -1), self.tcp_format, where)
        if self.fields["T_world_base"]:
            base = stack(self.fields["T_world_base"]).reshape(len(frames), 4, 4)
        else:
            base = np.broadcast_to(
                np.asarray(self.cfg.get("base_pose") or np.eye(4), np.float64), (len(frames), 4, 4)
            ).copy()
        cameras = {name: self._camera(frames, name, spec) for name, spec in self.camera_fields.items()}
        objects = None
        if self.fields["object_pose"]:
            objects = stack(self.fields["object_pose"]).reshape(len(frames), -1, 7)
        return Episode(
            index=index,
            timestamps=stack("timestamp"),
            tasks=frames.tasks(),
            gripper=gripper,
            cameras=cameras,
            joint_positions=joints,
            tcp_pose=tcp,
            T_ref_base=base,
            action=stack(self.fields["action"], np.float32).reshape(len(frames), -1) if self.fields["action"] else None,
            object_pose=objects,
            meta=dict(self.episode_meta.get(index, {})),
        )

    def _gripper(self, frames, g, position: int, where: str) -> np.ndarray:
        """One arm's gripper state per frame, from its own feature or from a joint of the state feature."""
        key = g.feature or self.fields["joint_positions"]
        if not key:
            raise ValueError(f"{where}: no gripper feature (source.gripper.feature) and no joint state to read it from")
        names = None if g.feature else self._state_names(key)
        if not g.feature and not names:
            raise ValueError(
                f"{where}: {key!r} has no joint names, so the gripper joint {g.joint!r} cannot be found; "
                "set source.gripper {feature, index, open, closed}"
            )
        rows = frames.array(key)
        values = [
            pick_entry(np.asarray(row).reshape(-1), names, g, position, f"{where} frame {k} feature {key!r}")
            for k, row in enumerate(rows)
        ]
        return g.normalise(values, f"{where} feature {key!r}")

    def _camera(self, frames, name, spec) -> CameraFrames:
        rgb = frames.rgb(spec["rgb"])
        depth = None
        if spec.get("depth"):
            depth = frames.array(spec["depth"])
            depth = depth.reshape(depth.shape[0], *depth.shape[-2:]) if depth.ndim == 4 else depth
            depth = depth.astype(_declared_dtype(self.features[spec["depth"]], depth.dtype), copy=False)
        n = len(frames)
        K = frames.array(spec["K"], np.float64) if spec.get("K") else np.full((n, 3, 3), np.nan)
        T = frames.array(spec["T_world_cam"], np.float64) if spec.get("T_world_cam") else np.full((n, 4, 4), np.nan)
        return CameraFrames(rgb, depth, K.reshape(n, 3, 3), T.reshape(n, 4, 4))


def check_lerobot_files(root: Path) -> None:
    """Every file a LeRobot v3.0 dataset needs is present and readable; otherwise a ``FileNotFoundError`` /
    ``StoreError`` names what is missing (lerobot itself would go looking on the Hub and say it is offline)."""
    import json

    info_path = root / "meta" / "info.json"
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: the LeRobot dataset folder does not exist")
    if not info_path.exists():
        raise FileNotFoundError(f"{root}: not a LeRobot dataset folder (no meta/info.json)")
    try:
        info = json.loads(info_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{info_path}: not valid JSON ({err})") from None
    if info.get("codebase_version") != "v3.0":
        raise ValueError(
            f"{info_path}: codebase_version {info.get('codebase_version')!r}; this reader needs LeRobot v3.0 "
            "(convert older datasets with lerobot's convert_dataset_v21_to_v30)"
        )
    if not (root / "meta" / "tasks.parquet").exists():
        raise FileNotFoundError(f"{root}: meta/tasks.parquet is missing")
    episode_files = sorted((root / "meta" / "episodes").rglob("*.parquet"))
    if not episode_files:
        raise FileNotFoundError(
            f"{root}: no episode metadata (meta/episodes/*/*.parquet); the dataset was not finalised "
            "(its writer must call dataset.finalize()) or the folder was deleted"
        )
    for path in [root / "meta" / "tasks.parquet", *episode_files]:
        read_parquet(path, columns=[])
    import pyarrow as pa

    episodes = pa.concat_tables(
        [read_parquet(p, columns=["episode_index", "data/chunk_index", "data/file_index"]) for p in episode_files]
    )
    template = str(info.get("data_path", "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"))
    needed: dict[Path, int] = {}
    for e, c, f in zip(
        *(episodes.column(k).to_pylist() for k in ("episode_index", "data/chunk_index", "data/file_index"))
    ):
        needed.setdefault(root / template.format(chunk_index=int(c), file_index=int(f)), int(e))
    for path, episode in sorted(needed.items()):
        if not path.exists():
            raise FileNotFoundError(f"{path}: missing; meta/episodes says episode {episode} is stored there")
        read_parquet(path, columns=[])


#: EE pose layouts found in public datasets -> entries per arm.
POSE_FORMATS = {"xyz_quat_xyzw": 7, "xyz_quat_wxyz": 7, "xyz_axis_angle": 6, "xyz_euler_xyz": 6}


def pose7(raw: np.ndarray, fmt: str, where: str) -> np.ndarray:
    """(T, A, k) poses in ``fmt`` -> (T, A, 7) ``[x, y, z, qx, qy, qz, qw]``."""
    from scipy.spatial.transform import Rotation

    if raw.shape[-1] != POSE_FORMATS[fmt]:
        raise ValueError(
            f"{where}: tcp_pose has {raw.shape[-1]} entries per arm; format {fmt} needs {POSE_FORMATS[fmt]}"
        )
    rot = raw[..., 3:].reshape(-1, raw.shape[-1] - 3)
    if fmt == "xyz_quat_xyzw":
        q = rot
    elif fmt == "xyz_quat_wxyz":
        q = rot[:, [1, 2, 3, 0]]
    elif fmt == "xyz_axis_angle":
        q = Rotation.from_rotvec(rot).as_quat()
    else:
        q = Rotation.from_euler("xyz", rot).as_quat()
    return np.concatenate([raw[..., :3], q.reshape(raw.shape[:-1] + (4,))], axis=-1)


def _sliced(values: np.ndarray, bounds) -> np.ndarray:
    return values if bounds is None else values[:, int(bounds[0]) : int(bounds[1])]


def _image_hw(feature: dict) -> tuple[int, int]:
    """(height, width) of an image or video feature, whichever axis order its names declare."""
    names = list(feature.get("names") or ["height", "width", "channels"])
    shape = feature["shape"]
    if names[:1] == ["channels"]:
        return shape[1], shape[2]
    return shape[0], shape[1]
