"""One episode's rows of a LeRobot v3.0 dataset, two ways: straight from its Arrow table, or item by item through
``LeRobotDataset.__getitem__``.

``LeRobotDataset[i]`` turns every frame into torch tensors (images decoded to float CHW, each feature through
``datasets``' decoding checks): about 10 ms a frame for two 128² RGB-D cameras, most of ingestion's time. The Arrow
path reads the same rows (``dataset.hf_dataset``, the table lerobot itself indexes) as whole columns and decodes PNG
images with OpenCV, giving the values lerobot gives (`tests/data/test_lerobot_fast.py` compares them frame for
frame), float64 features rounded to float32 as lerobot's torch conversion rounds them. Video features need lerobot's
decoder, so a dataset whose mapped cameras are videos is read item by item (``source.reader: lerobot`` forces that
path everywhere)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa

#: ``source.reader``: how episodes are read (the values are the same; only the speed differs).
READERS = ("arrow", "lerobot")


class ItemFrames:
    """Frames ``start:stop`` through lerobot's own ``__getitem__``."""

    def __init__(self, dataset, start: int, stop: int):
        self.items = [dataset[i] for i in range(start, stop)]

    def __len__(self) -> int:
        return len(self.items)

    def array(self, key: str, dtype=None) -> np.ndarray:
        return np.stack([np.asarray(it[key], dtype=dtype) for it in self.items])

    def rgb(self, key: str) -> np.ndarray:
        return np.stack([to_uint8_hwc(it[key]) for it in self.items])

    def tasks(self) -> list[str]:
        return [it["task"] for it in self.items]


class ArrowFrames:
    """Frames ``start:stop`` as whole columns of the Arrow table lerobot reads (``dataset.hf_dataset``)."""

    def __init__(self, dataset, start: int, stop: int):
        self.table = dataset.hf_dataset.with_format("arrow")[start:stop]
        self.task_names = dataset.meta.tasks

    def __len__(self) -> int:
        return self.table.num_rows

    def array(self, key: str, dtype=None) -> np.ndarray:
        column = self.table.column(key).combine_chunks()
        if isinstance(column.type, pa.ExtensionType):  # datasets' ArrayND: a nested list with a fixed shape
            shape = tuple(column.type.shape)
            column = column.storage
        else:
            shape, kind = [], column.type
            while pa.types.is_fixed_size_list(kind):
                shape.append(kind.list_size)
                kind = kind.value_type
            shape = tuple(shape)
        while (
            pa.types.is_list(column.type)
            or pa.types.is_large_list(column.type)
            or pa.types.is_fixed_size_list(column.type)
        ):
            column = column.flatten()
        values = column.to_numpy(zero_copy_only=False)
        rows = len(self)
        if values.size != rows * int(np.prod(shape)):  # lists of varying length: one vector per row
            shape = (values.size // max(rows, 1),)
        values = values.reshape(rows, *shape)
        if values.dtype == np.float64:  # lerobot's reader hands float64 features back as float32: so do we
            values = values.astype(np.float32)
        return values if dtype is None else values.astype(dtype, copy=False)

    def rgb(self, key: str) -> np.ndarray:
        import cv2

        data = self.table.column(key).combine_chunks().field("bytes").to_pylist()
        if any(b is None for b in data):
            raise ValueError(f"{key}: an image stored by path, not by bytes")
        images = [cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_UNCHANGED) for b in data]
        return np.stack([_rgb8(im, key) for im in images])

    def tasks(self) -> list[str]:
        return [str(self.task_names.iloc[int(i)].name) for i in self.array("task_index")]


def _rgb8(image: np.ndarray | None, key: str) -> np.ndarray:
    """An OpenCV-decoded PNG (BGR, BGRA or grey) as (H, W, 3) uint8 RGB, as lerobot's reader gives it."""
    import cv2

    if image is None or image.dtype != np.uint8:
        raise ValueError(f"{key}: not an 8-bit image")
    if image.ndim == 2:
        return np.repeat(image[..., None], 3, axis=-1)
    return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB if image.shape[-1] == 4 else cv2.COLOR_BGR2RGB)


def to_uint8_hwc(image) -> np.ndarray:
    """lerobot yields float CHW in [0, 1] (decoded from uint8), so this inverts it exactly."""
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[0] in (1, 3) and a.shape[-1] not in (1, 3):
        a = np.moveaxis(a, 0, -1)
    if a.dtype != np.uint8:
        a = np.clip(np.rint(a.astype(np.float32) * 255.0), 0, 255).astype(np.uint8)
    if a.shape[-1] == 1:
        a = np.repeat(a, 3, axis=-1)
    return np.ascontiguousarray(a)


def episode_frames(dataset, start: int, stop: int, camera_keys: list[str], reader: str = "arrow"):
    """The reader for one episode: Arrow unless ``reader`` is ``lerobot`` or a mapped camera is a video."""
    if reader not in READERS:
        raise ValueError(f"source.reader must be one of {READERS}, got {reader!r}")
    videos = any(dataset.meta.features[k]["dtype"] == "video" for k in camera_keys)
    if reader == "lerobot" or videos:
        return ItemFrames(dataset, start, stop)
    try:
        return ArrowFrames(dataset, start, stop)
    except (KeyError, TypeError, AttributeError):  # a table layout this reader does not know: lerobot's own
        return ItemFrames(dataset, start, stop)
