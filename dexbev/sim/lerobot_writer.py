"""Write LeRobot v3.0 datasets a whole episode at a time: lerobot's layout and metadata, a fraction of its cost.

``LeRobotDataset.add_frame`` / ``save_episode`` write each image as a PNG file (zlib level 6), read every one
back to sample statistics, and copy them into Parquet with a per-row ``datasets.map``: about 40 ms per frame
of two 128² RGB-D cameras, more than the simulation that made the frame. ``LeRobotWriter`` keeps lerobot's own
pieces for everything that defines the format (``LeRobotDatasetMetadata`` writes ``meta/``: info, tasks,
episodes and their statistics; ``validate_frame`` checks each frame; ``compute_episode_stats`` /
``get_feature_stats`` compute the statistics, on the same sampled images), and builds each episode's Arrow table
from the stacked arrays directly, with the images PNG-encoded in memory (OpenCV, zlib level 1) into the same
``{bytes, path}`` struct. ``LeRobotDataset`` reads the result value for value as it reads lerobot's own writer's
(``tests/sim/test_lerobot_writer.py``); only the PNG files are bigger (about 17 %, zlib level 1).

    writer = LeRobotWriter(repo_id, root, fps=20, features=features, robot_type="panda")
    writer.save_episode(frames)   # the frames as ``add_frame`` takes them, each with its "task"
    writer.finalize()
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

#: zlib level of the PNGs; lossless at any level, 1 is four times faster than lerobot's 6 for 17% more bytes.
PNG_LEVEL = 1


class LeRobotWriter:
    def __init__(self, repo_id: str, root: str | Path, fps: int, features: dict, robot_type: str | None = None):
        from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
        from lerobot.datasets.utils import get_hf_features_from_features

        self.meta = LeRobotDatasetMetadata.create(repo_id, fps, features, robot_type, root, use_videos=False)
        self.root = Path(root)
        self.features = self.meta.features
        self.hf_features = get_hf_features_from_features(self.features)
        self.schema = self.hf_features.arrow_schema
        self._writer: pq.ParquetWriter | None = None
        self._file = (0, 0)
        self._file_start_frame = 0
        self._frames = 0

    # -- one episode ------------------------------------------------------------------------------
    def save_episode(self, frames: list[dict]) -> int:
        """Append one episode (a list of ``add_frame`` dicts, each with its ``task``); returns its index."""
        from lerobot.datasets.utils import validate_frame

        if not frames:
            raise ValueError(f"{self.root}: an episode needs at least one frame")
        episode = self.meta.total_episodes
        for i, frame in enumerate(frames):
            try:
                validate_frame(frame, self.features)
            except ValueError as err:
                raise ValueError(f"{self.root}: episode {episode}, frame {i}: {err}") from None
        n = len(frames)
        tasks = [str(f["task"]) for f in frames]
        self.meta.save_episode_tasks(list(dict.fromkeys(tasks)))
        columns = self._columns(frames, episode, [self.meta.get_task_index(t) for t in tasks])
        stats = self._stats(columns)
        metadata = self._write(columns, n)
        self.meta.save_episode(episode, n, list(dict.fromkeys(tasks)), stats, metadata)
        return episode

    def _columns(self, frames: list[dict], episode: int, task_index: list[int]) -> dict:
        n = len(frames)
        out = {}
        for key, ft in self.features.items():
            if key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
                continue
            values = [f[key] for f in frames]
            out[key] = values if ft["dtype"] == "image" else np.stack([np.asarray(v) for v in values])
        out["timestamp"] = np.arange(n) / self.meta.fps  # float64 for the statistics, as lerobot's; stored float32
        out["frame_index"] = np.arange(n, dtype=np.int64)
        out["episode_index"] = np.full(n, episode, np.int64)
        out["index"] = np.arange(self.meta.total_frames, self.meta.total_frames + n, dtype=np.int64)
        out["task_index"] = np.asarray(task_index, np.int64)
        return out

    def _stats(self, columns: dict) -> dict:
        """lerobot's per-episode statistics: ``compute_episode_stats`` for arrays; for images, lerobot's own
        sampling and downsampling of the frames, taken from memory instead of read back from the PNG files."""
        from lerobot.datasets.compute_stats import auto_downsample_height_width, compute_episode_stats, sample_indices

        arrays = {k: v for k, v in columns.items() if self.features[k]["dtype"] != "image"}
        stats = compute_episode_stats(arrays, {k: self.features[k] for k in arrays})
        for key, images in columns.items():
            if self.features[key]["dtype"] != "image":
                continue
            sampled = np.stack([auto_downsample_height_width(_chw(images[i])) for i in sample_indices(len(images))])
            s = uint8_image_stats(sampled)
            stats[key] = {k: v if k == "count" else np.squeeze(v / 255.0, axis=0) for k, v in s.items()}
        return {k: stats[k] for k in columns if k in stats}

    def _table(self, columns: dict) -> pa.Table:
        arrays = []
        for field in self.schema:
            values = columns[field.name]
            if self.features[field.name]["dtype"] == "image":
                arrays.append(_image_array(values))
            else:
                arrays.append(_arrow_array(np.asarray(values), field.type))
        return pa.Table.from_arrays(arrays, schema=self.schema)

    def _write(self, columns: dict, n: int) -> dict:
        """Write the episode into the current data file, or the next one where lerobot would start it (the file
        would pass ``data_files_size_in_mb``); returns the episode's data location."""
        from lerobot.datasets.utils import update_chunk_file_indices

        if self._writer is not None:
            size_mb = self._path().stat().st_size / 1024**2
            per_frame = size_mb / max(1, self._frames - self._file_start_frame)
            if size_mb + per_frame * n >= self.meta.data_files_size_in_mb:
                self._writer.close()
                self._writer = None
                self._file = update_chunk_file_indices(*self._file, self.meta.chunks_size)
                self._file_start_frame = self._frames
        table = self._table(columns)
        if self._writer is None:
            path = self._path()
            path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = pq.ParquetWriter(path, schema=self.schema, compression="snappy", use_dictionary=True)
        self._writer.write_table(table)
        start = self._frames
        self._frames += n
        return {
            "data/chunk_index": self._file[0],
            "data/file_index": self._file[1],
            "dataset_from_index": start,
            "dataset_to_index": self._frames,
        }

    def _path(self) -> Path:
        return self.root / self.meta.data_path.format(chunk_index=self._file[0], file_index=self._file[1])

    def finalize(self) -> None:
        """Close the data file and flush the episode metadata (lerobot cannot read the dataset before this)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        self.meta._close_writer()  # lerobot's own finalize() does the same for its metadata
        stats_in_feature_order(self.meta)


class LeRobotFrameWriter:
    """lerobot's own writer behind ``LeRobotWriter``'s two calls (``writer: lerobot``): the reference path."""

    def __init__(self, repo_id: str, root: str | Path, fps: int, features: dict, robot_type: str | None = None):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        self.dataset = LeRobotDataset.create(
            repo_id, fps=fps, features=features, root=root, robot_type=robot_type, use_videos=False
        )

    def save_episode(self, frames: list[dict]) -> int:
        for frame in frames:
            self.dataset.add_frame(dict(frame))  # add_frame pops "task" and "timestamp"
        with _datasets_bars_off():
            self.dataset.save_episode()
        return int(self.dataset.meta.total_episodes - 1)

    def finalize(self) -> None:
        with _datasets_bars_off():
            self.dataset.finalize()
        stats_in_feature_order(self.dataset.meta)


def stats_in_feature_order(meta) -> None:
    """Rewrite ``meta/stats.json`` with its features in the dataset's order. lerobot aggregates the statistics over
    a set of feature names, so their order in the file follows the process's string hashing: two runs that write
    the same values would write different files."""
    from lerobot.datasets.utils import write_stats

    if meta.stats:
        order = [k for k in meta.features if k in meta.stats] + sorted(set(meta.stats) - set(meta.features))
        meta.stats = {k: meta.stats[k] for k in order}
        write_stats(meta.stats, meta.root)


WRITERS = {"dexbev": LeRobotWriter, "lerobot": LeRobotFrameWriter}


def open_writer(kind: str, repo_id: str, root, fps: int, features: dict, robot_type: str | None = None):
    """``writer:`` in a config: ``dexbev`` (``LeRobotWriter``) or ``lerobot`` (its own add_frame/save_episode)."""
    if kind not in WRITERS:
        raise ValueError(f"writer: {kind!r} is not one of {sorted(WRITERS)}")
    return WRITERS[kind](repo_id, root, fps, features, robot_type)


@contextmanager
def _datasets_bars_off():
    """lerobot's writer runs a `datasets` pass with a bar of its own per episode; the caller's bar says
    enough. Their previous state is restored after."""
    from datasets.utils import are_progress_bars_disabled, disable_progress_bars, enable_progress_bars

    was = are_progress_bars_disabled()
    disable_progress_bars()
    try:
        yield
    finally:
        if not was:
            enable_progress_bars()


def uint8_image_stats(images: np.ndarray) -> dict:
    """``get_feature_stats(images, axis=(0, 2, 3), keepdims=True)`` for uint8 ``(N, C, H, W)`` images, value for
    value, from each channel's 256 value counts instead of its N·H·W pixels (ten times faster at 128²).

    Every statistic lerobot's ``RunningQuantileStats`` keeps is a function of those counts: sums of integers are
    exact in float64, so the means are the same numbers, and ``np.histogram`` puts each value in the same bin
    whether it is counted once per pixel or once with its count as weight. (lerobot squares the uint8 pixels
    in uint8, so its ``std`` of images wraps; it is reproduced as it is, being the format's number.)"""
    from lerobot.datasets.compute_stats import RunningQuantileStats, _reshape_stats_by_axis

    images = np.asarray(images)
    if images.dtype != np.uint8 or images.ndim != 4:
        raise ValueError(f"uint8_image_stats takes uint8 (N, C, H, W) images, not {images.dtype} {images.shape}")
    n, channels = images.shape[0], images.shape[1]
    pixels = images.size // channels
    if pixels < 2:
        from lerobot.datasets.compute_stats import get_feature_stats

        return get_feature_stats(images, axis=(0, 2, 3), keepdims=True)
    levels = np.arange(256, dtype=np.uint8)
    counts = np.stack([np.bincount(images[:, c].reshape(-1), minlength=256) for c in range(channels)])
    running = RunningQuantileStats()
    running._count = pixels
    running._mean = (counts @ levels.astype(np.int64)).astype(np.float64) / pixels
    running._mean_of_squares = (counts @ (levels * levels).astype(np.int64)).astype(np.float64) / pixels
    running._min = np.array([levels[counts[c] > 0].min() for c in range(channels)], np.uint8)
    running._max = np.array([levels[counts[c] > 0].max() for c in range(channels)], np.uint8)
    running._bin_edges = [
        np.linspace(running._min[c] - 1e-10, running._max[c] + 1e-10, running._num_quantile_bins + 1)
        for c in range(channels)
    ]
    running._histograms = []
    for c in range(channels):
        present = counts[c] > 0
        hist, _ = np.histogram(levels[present], bins=running._bin_edges[c], weights=counts[c][present])
        running._histograms.append(np.zeros(running._num_quantile_bins) + hist)
    stats = running.get_statistics()
    stats["count"] = np.array([n])
    return _reshape_stats_by_axis(stats, (0, 2, 3), True, images.shape)


def _chw(image) -> np.ndarray:
    a = np.asarray(image)
    return np.ascontiguousarray(a.transpose(2, 0, 1)) if a.ndim == 3 and a.shape[-1] in (1, 3, 4) else a


def _png(image) -> bytes:
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise ValueError(f"images are written as 8-bit PNGs; got {a.dtype}")
    if a.ndim == 3 and a.shape[0] in (1, 3) and a.shape[-1] not in (1, 3):
        a = a.transpose(1, 2, 0)  # CHW, as lerobot also accepts
    if a.ndim == 3 and a.shape[-1] == 3:
        a = a[..., ::-1]  # OpenCV writes BGR
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(a), [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL])
    if not ok:
        raise ValueError(f"OpenCV could not encode an image of shape {a.shape} as PNG")
    return buf.tobytes()


def _image_array(images: list) -> pa.Array:
    """lerobot's image cells: the PNG's bytes and the file name its own writer would have staged it under."""
    data = pa.array([_png(im) for im in images], pa.binary())
    names = pa.array([f"frame-{i:06d}.png" for i in range(len(images))], pa.string())
    return pa.StructArray.from_arrays([data, names], names=["bytes", "path"])


def _arrow_array(values: np.ndarray, type_: pa.DataType) -> pa.Array:
    """``values`` (frames first) as an Arrow array of ``type_``: a scalar, a fixed-size list (lerobot's 1-D
    features) or a ``datasets`` ArrayND extension over nested lists."""
    n = len(values)
    if isinstance(type_, pa.ExtensionType):
        leaf = type_.storage_type
        while pa.types.is_list(leaf):
            leaf = leaf.value_type
        storage = pa.array(values.reshape(-1).astype(leaf.to_pandas_dtype()), leaf)
        for size in reversed(values.shape[1:]):
            storage = pa.ListArray.from_arrays(pa.array(np.arange(0, len(storage) + 1, size, dtype=np.int32)), storage)
        return pa.ExtensionArray.from_storage(type_, storage)
    if pa.types.is_fixed_size_list(type_):
        flat = pa.array(values.reshape(-1).astype(type_.value_type.to_pandas_dtype()), type_.value_type)
        return pa.FixedSizeListArray.from_arrays(flat, type_.list_size)
    return pa.array(values.reshape(n).astype(type_.to_pandas_dtype()), type_)
