"""The episode store: one folder per dataset and stage, Parquet per episode, a JSON manifest.

    <root>/dataset.json                     the dataset's facts (DatasetInfo) and its episode list
    <root>/episodes/episode_000000.parquet  one episode, schema ``episode_schema`` (docs/data.md)

A stage writes into ``.<name>.partial-<config hash>/`` beside the final folder: each episode file
is written to a temporary name and renamed, and the manifest is written last. ``commit`` swaps the
finished folder into place, so readers only ever see a complete store, a crash leaves the previous
version intact, and rerunning the stage with the same config skips the episodes already written.

Readable without dexbev: ``pyarrow.dataset.dataset(root / "episodes")`` or, in DuckDB,
``SELECT * FROM '<root>/episodes/*.parquet'``.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from dexbev.data.arrow import episode_schema, episode_to_table, table_to_episode
from dexbev.data.episode import Episode, Stage
from dexbev.io import DiskFullError, PartialDir, atomic_path, write_json
from dexbev.names import check_name

FORMAT = "dexbev-episodes/1"
_EPISODE_META = b"dexbev.episode"


@dataclass
class DatasetInfo:
    """Per-dataset facts of a store (``dataset.json``)."""

    name: str
    stage: Stage
    robot: str
    arms: list[str]
    fps: float
    cameras: dict[str, dict]  # name -> {height, width, depth, depth_source, depth_scale, calibration}
    source: dict  # what the episodes were read from
    config_hash: str  # hash of the resolved dataset config (plus the upstream store's, for derived stages)
    joint_names: list[str] | None = None
    action_dim: int | None = None
    has_tcp_pose: bool = False
    has_base: bool = False
    objects: list[str] = field(default_factory=list)  # names of the privileged object poses (sim-born data)
    bev: dict = field(default_factory=dict)  # frame designation, dataset T_world_bev (null: per episode), RoI
    depth_scale: dict = field(default_factory=dict)  # camera -> the scale applied to its integer depth at ingestion
    provenance: dict = field(default_factory=dict)  # what each stage did: calibration, ICP, overrides, statistics
    episodes: list[dict] = field(default_factory=list)  # [{index, file, frames, task, meta}]
    format: str = FORMAT

    def schema(self) -> pa.Schema:
        return episode_schema(
            self.stage,
            self.cameras,
            len(self.arms),
            len(self.joint_names or []) or None,
            self.action_dim,
            self.has_tcp_pose,
            self.has_base,
            len(self.objects),
        )

    @property
    def n_frames(self) -> int:
        return sum(e["frames"] for e in self.episodes)

    def check_names(self, where: str) -> None:
        """The names a store's readers make paths of (the dataset, the robot, each camera: the BEV cache writes
        ``<camera>.rgb.npy``), whether they came from a config or from the data."""
        check_name(self.name, "dataset", f"{where}: name")
        check_name(self.robot, "robot", f"{where}: robot")
        for cam in self.cameras:
            check_name(cam, "camera", f"{where}: cameras")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> DatasetInfo:
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in known})


class StoreError(ValueError):
    """A store that cannot be read; the message names the file."""


class EpisodeStore:
    """A committed store, read-only."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        manifest = self.root / "dataset.json"
        if not manifest.exists():
            raise StoreError(f"{self.root}: not an episode store (no dataset.json); run the stage that writes it")
        try:
            self.info = DatasetInfo.from_dict(json.loads(manifest.read_text()))
        except (json.JSONDecodeError, TypeError) as err:
            raise StoreError(f"{manifest}: unreadable manifest: {err}") from err
        if self.info.format != FORMAT:
            raise StoreError(f"{manifest}: format {self.info.format!r}, expected {FORMAT!r}")
        try:
            self.info.check_names(str(manifest))
        except ValueError as err:
            raise StoreError(str(err)) from err

    def __len__(self) -> int:
        return len(self.info.episodes)

    def __iter__(self):
        for i in range(len(self)):
            yield self.read(i)

    @property
    def episode_files(self) -> list[Path]:
        return [self.root / e["file"] for e in self.info.episodes]

    @property
    def parquet_glob(self) -> str:
        """The glob DuckDB reads: ``SELECT * FROM '<glob>'``."""
        return str(self.root / "episodes" / "*.parquet")

    def read(self, i: int, columns: list[str] | None = None) -> Episode:
        """The ``i``-th episode of the manifest (not necessarily episode index ``i``)."""
        entry = self.info.episodes[i]
        table = read_parquet(self.root / entry["file"], columns)
        return table_to_episode(table, self.info.stage, self.info.cameras, len(self.info.arms), entry.get("meta", {}))


def committed_store(root: str | os.PathLike, config_hash: str) -> EpisodeStore | None:
    """The store at ``root`` if it was committed with this config hash (the stage has nothing to do)."""
    try:
        store = EpisodeStore(root)
    except StoreError:
        return None
    return store if store.info.config_hash == config_hash else None


def read_parquet(path: Path, columns: list[str] | None = None) -> pa.Table:
    """``pq.read_table`` with an error that names the file when it is empty, truncated or corrupt."""
    path = Path(path)
    if not path.exists():
        raise StoreError(f"{path}: file is missing")
    if path.stat().st_size == 0:
        raise StoreError(f"{path}: file is empty (0 bytes); rerun the stage that writes it")
    try:
        return pq.read_table(path, columns=columns)
    except (pa.ArrowInvalid, pa.ArrowIOError, OSError) as err:
        raise StoreError(f"{path}: not a readable Parquet file ({err})") from err


class StoreWriter:
    """Writes a store under a partial folder and commits it atomically; resumable by config hash.

    ``shard=True`` opens the partial folder as one of several writers of the same store running at once (each
    writes its own episodes; ``dexbev.data.ingest.ingest_shard``): it leaves other writers' files alone."""

    def __init__(self, root: str | os.PathLike, info: DatasetInfo, shard: bool = False):
        self.final = Path(root)
        self.info = info
        info.check_names(f"{self.final} (dataset.json, from {info.source.get('location', 'its source')})")
        self._dir = PartialDir(self.final, info.config_hash, clean=not shard)
        if not shard:
            self._dir.abandon_others()
        self.partial = self._dir.path
        (self.partial / "episodes").mkdir(parents=True, exist_ok=True)
        self.schema = info.schema()

    def _file(self, index: int) -> Path:
        return self.partial / "episodes" / f"episode_{index:06d}.parquet"

    def done(self, index: int) -> bool:
        """True when a previous (crashed) run with the same config already wrote this episode."""
        path = self._file(index)
        if not path.exists():
            return False
        try:
            pq.read_metadata(path)
            return True
        except Exception:  # a damaged leftover is rewritten
            path.unlink()
            return False

    def write(self, ep: Episode) -> Path:
        table = episode_to_table(ep, self.info.stage, self.schema)
        meta = {"index": ep.index, "frames": ep.n_frames, "task": ep.tasks[0], "meta": ep.meta}
        table = table.replace_schema_metadata({_EPISODE_META: json.dumps(meta, default=_json_default).encode()})
        path = self._file(ep.index)
        try:
            with atomic_path(path) as tmp:
                pq.write_table(table, tmp, compression="zstd", row_group_size=max(1, ep.n_frames))
        except DiskFullError as err:
            raise DiskFullError(path, self.partial) from err
        return path

    def commit(self, summarise=None) -> EpisodeStore:
        """Write the manifest from the episode files and swap the store into place.

        ``summarise(entries) -> dict``, when given, fills the manifest's ``provenance`` from the
        episode entries (``{index, frames, task, meta}``).
        """
        entries = []
        for path in sorted((self.partial / "episodes").glob("episode_*.parquet")):
            meta = json.loads(pq.read_schema(path).metadata[_EPISODE_META])
            meta["file"] = str(path.relative_to(self.partial))
            entries.append(meta)
        if not entries:
            raise StoreError(f"{self.final}: no episodes were written")
        self.info.episodes = entries
        if summarise is not None:
            self.info.provenance = summarise(entries)
        write_json(self.partial / "dataset.json", json.loads(json.dumps(self.info.to_dict(), default=_json_default)))
        return EpisodeStore(self._dir.commit())


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
