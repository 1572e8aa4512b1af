"""How a BEV cache shard stores its fields: the small ones as ``.npy`` rows, the images and maps encoded row by row.

    <field>.npy    the rows as they are, memory-mapped by the loader (proprio, actions, K, T_bev_cam, ids: small)
    <field>.rows   one encoded blob per row after a header (``ROWS_MAGIC``, a JSON line with the codec, the row's
                   dtype and shape, then the blobs' end offsets as int64): read with one ``pread`` per row

The codecs (``codec_of`` picks one from the field's name, dtype and size):

* ``png``: uint8 images, PNG at zlib level 1 (lossless);
* ``f16_zstd``: float16 maps (BEV height, the robot layer), zstd of the bytes split into their high and low halves,
  which turns NaN holes and smooth surfaces into long runs (lossless);
* ``depth_png``: a camera's vertex map ``<cam>.vertex``, stored as the depth it was lifted from
  (``<cam>.depth.rows``: uint16 PNG in steps of ``DEPTH_STEP_M``, 0 where there is none) and lifted again on read
  with the shard's ``<cam>.K`` and ``<cam>.T_bev_cam``, as ``dexbev.data.cache.view_sample`` lifts a live frame.
  The depth's quantum (0.25 mm: at most 0.125 mm along the ray) is finer than the float16 vertex map it replaces
  (0.5-2 mm spacing at 0.5-4 m), and the vertex map comes back as float16 as before.

Every decoder is independent of the process that wrote the file, so a shard reads the same on any machine.
"""

from __future__ import annotations

import json
import mmap
import os
from pathlib import Path

import numpy as np

ROWS_MAGIC = b"DEXBEV-ROWS/1\n"
#: The depth quantum of ``depth_png`` (uint16: depths up to 16.38 m; farther ones are stored as holes).
DEPTH_STEP_M = 0.00025
#: Rows smaller than this stay ``.npy`` (encoding them saves nothing worth a decode).
MIN_ENCODED_BYTES = 4096


def codec_of(field: str, dtype: str, shape: tuple[int, ...]) -> str:
    """How a cache field is stored: ``npy``, ``png``, ``f16_zstd`` or ``depth_png``."""
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if field.endswith(".vertex"):
        return "depth_png"
    if size < MIN_ENCODED_BYTES:
        return "npy"
    if dtype == "uint8" and len(shape) in (2, 3) and (len(shape) == 2 or shape[-1] in (1, 3, 4)):
        return "png"
    if dtype == "float16":
        return "f16_zstd"
    return "npy"


def stored_name(field: str, codec: str) -> str:
    """The file a field's rows are in."""
    if codec == "npy":
        return f"{field}.npy"
    if codec == "depth_png":
        return f"{field.removesuffix('.vertex')}.depth.rows"
    return f"{field}.rows"


# -- writing --------------------------------------------------------------------------------------------------------


def write_field(folder: Path, field: str, codec: str, rows: np.ndarray) -> None:
    """Write a field's rows (for ``depth_png``, the (n, h, w) depth in metres) to its file in ``folder``."""
    path = Path(folder) / stored_name(field, codec)
    if codec == "npy":
        np.save(path, rows)
        return
    blobs = [_ENCODERS[codec](row) for row in rows]
    header = {"codec": codec, "dtype": str(rows.dtype), "shape": list(rows.shape[1:]), "rows": len(rows)}
    ends = np.cumsum([len(b) for b in blobs], dtype=np.int64) if blobs else np.zeros(0, np.int64)
    with open(path, "wb") as f:
        f.write(ROWS_MAGIC + json.dumps(header).encode() + b"\n")
        f.write(ends.tobytes())
        for b in blobs:
            f.write(b)


def _png(image: np.ndarray) -> bytes:
    import cv2

    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    ok, data = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise ValueError(f"PNG encoding failed for a {image.shape} {image.dtype} row")
    return data.tobytes()


def _f16_zstd(row: np.ndarray) -> bytes:
    import zstandard

    halves = np.ascontiguousarray(row, np.float16).view(np.uint8).reshape(-1, 2).T
    return zstandard.ZstdCompressor(level=3).compress(np.ascontiguousarray(halves).tobytes())


def quantise_depth(depth: np.ndarray) -> np.ndarray:
    """Depth in metres as ``depth_png``'s uint16 steps (0: no depth, or beyond the range)."""
    steps = np.round(np.nan_to_num(np.asarray(depth, np.float64), nan=0.0) / DEPTH_STEP_M)
    return np.where((steps >= 1) & (steps <= 65535), steps, 0).astype(np.uint16)


def _depth_png(depth: np.ndarray) -> bytes:
    return _png(quantise_depth(depth))


_ENCODERS = {"png": _png, "f16_zstd": _f16_zstd, "depth_png": _depth_png}


# -- reading --------------------------------------------------------------------------------------------------------


class NpyRows:
    """The rows of a C-order ``.npy`` file, memory-mapped with the kernel's read-around off (``MADV_RANDOM``), each
    row's pages asked for just before the row is copied out (``MADV_WILLNEED``): from a cold page cache a row costs
    one read of its own bytes, from a warm one a copy.

    Why not a plain map: each page fault on it reads the device's read-ahead window around the page (8 MB on this
    project's CI disk), so random rows over caches larger than RAM read ~15x the bytes they use and evict the page
    cache as they go (``benchmarks/loader.py``). The map is opened on the first read in each process (loader workers
    open their own).
    """

    def __init__(self, path: str | Path):
        self.path = str(path)
        with open(self.path, "rb") as f:
            version = np.lib.format.read_magic(f)
            read_header = (
                np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            )
            self.shape, fortran, self.dtype = read_header(f)
            self.offset = f.tell()
        if fortran and len(self.shape) > 1:
            raise ValueError(f"{self.path}: a Fortran-order array; the cache writes C order")
        self.row_bytes = int(np.prod(self.shape[1:], dtype=np.int64)) * self.dtype.itemsize
        expected, size = self.offset + self.row_bytes * int(self.shape[0]), os.path.getsize(self.path)
        if size < expected:
            raise OSError(
                f"{self.path}: cut short ({size} of {expected} bytes for {self.shape} {self.dtype}): a truncated file"
            )
        self._map = self._rows = self._pid = None

    def _open(self) -> None:
        with open(self.path, "rb") as f:
            self._map = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        if hasattr(mmap, "MADV_RANDOM"):
            self._map.madvise(mmap.MADV_RANDOM)
        count = int(np.prod(self.shape, dtype=np.int64))
        self._rows = np.frombuffer(self._map, self.dtype, count=count, offset=self.offset).reshape(self.shape)
        self._pid = os.getpid()

    def __len__(self) -> int:
        return int(self.shape[0])

    def __getitem__(self, row: int) -> np.ndarray:
        if not 0 <= row < self.shape[0]:
            raise IndexError(f"{self.path}: row {row} out of range (0..{self.shape[0] - 1})")
        if self._pid != os.getpid():
            self._open()
        if self.row_bytes and hasattr(mmap, "MADV_WILLNEED"):
            start = self.offset + row * self.row_bytes
            page = start - start % mmap.PAGESIZE
            self._map.madvise(mmap.MADV_WILLNEED, page, start + self.row_bytes - page)
        return np.array(self._rows[row])

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_map": None, "_rows": None, "_pid": None}


class EncodedRows:
    """The rows of a ``.rows`` file, one ``pread`` and one decode each (the file is opened once per process)."""

    def __init__(self, path: str | Path):
        self.path = str(path)
        with open(self.path, "rb") as f:
            if f.read(len(ROWS_MAGIC)) != ROWS_MAGIC:
                raise OSError(f"{self.path}: not a cache rows file (no {ROWS_MAGIC!r} header)")
            header = json.loads(f.readline())
            n = int(header["rows"])
            self.ends = np.frombuffer(f.read(8 * n), np.int64)
            self.start = f.tell()
        self.codec, self.dtype, self.shape = header["codec"], np.dtype(header["dtype"]), (n, *header["shape"])
        size = os.path.getsize(self.path)
        if len(self.ends) != n or (n and self.start + int(self.ends[-1]) > size):
            raise OSError(f"{self.path}: cut short ({size} bytes; its header promises {n} rows): a truncated file")
        self._fd = self._pid = None

    def __len__(self) -> int:
        return int(self.shape[0])

    def blob(self, row: int) -> bytes:
        if not 0 <= row < self.shape[0]:
            raise IndexError(f"{self.path}: row {row} out of range (0..{self.shape[0] - 1})")
        if self._pid != os.getpid():
            self._fd, self._pid = os.open(self.path, os.O_RDONLY), os.getpid()
        begin = int(self.ends[row - 1]) if row else 0
        return os.pread(self._fd, int(self.ends[row]) - begin, self.start + begin)

    def __getitem__(self, row: int) -> np.ndarray:
        data = self.blob(row)
        if self.codec == "f16_zstd":
            import zstandard

            halves = np.frombuffer(zstandard.ZstdDecompressor().decompress(data), np.uint8).reshape(2, -1)
            bits = halves[0].astype(np.uint16) | (halves[1].astype(np.uint16) << 8)  # low, high byte planes
            return bits.view(np.float16).reshape(self.shape[1:])
        image = _decode_png(data, self.path, row)
        if self.codec == "depth_png":
            depth = image.astype(np.float32) * np.float32(DEPTH_STEP_M)
            depth[image == 0] = np.nan
            return depth
        return image.reshape(self.shape[1:])

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_fd": None, "_pid": None}


def _decode_png(data: bytes, path: str, row: int) -> np.ndarray:
    import cv2

    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise OSError(f"{path}: row {row} is not a readable PNG (a damaged file)")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if image.ndim == 3 else image


class VertexRows:
    """``<cam>.vertex`` rows lifted from the stored depth with the shard's ``<cam>.K`` and ``<cam>.T_bev_cam``."""

    def __init__(self, depth: EncodedRows, K, T_bev_cam):
        self.depth, self.K, self.T, self.path = depth, K, T_bev_cam, depth.path
        self.shape, self.dtype = (len(depth), *depth.shape[1:], 3), np.dtype(np.float16)
        self._rays: dict[bytes, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.depth)

    def __getitem__(self, row: int) -> np.ndarray:
        """``aligned_vertex_map(depth, K, T_bev_cam)`` as float16, with each ``K``'s pixel rays built once."""
        from dexbev.geometry.camera import pixel_rays
        from dexbev.geometry.se3 import check_transform

        depth, K = self.depth[row], self.K[row]
        T = check_transform(self.T[row].astype(np.float64), f"{self.path} row {row}: T_bev_cam")
        key = K.tobytes()
        if key not in self._rays:
            self._rays = {key: pixel_rays(K.astype(np.float64), *depth.shape)}  # one camera: one K, mostly
        rays = self._rays[key] @ T[:3, :3].T
        return (rays * depth[..., None] + T[:3, 3]).astype(np.float16)  # NaN depth: NaN vertex


def open_field(folder: str | Path, field: str, codec: str):
    """A row reader of a shard's field (``rows[i]`` -> ndarray, ``len(rows)``): ``NpyRows``, ``EncodedRows`` or
    ``VertexRows``."""
    folder = Path(folder)
    path = folder / stored_name(field, codec)
    if codec == "npy":
        return NpyRows(path)
    if codec == "depth_png":
        cam = field.removesuffix(".vertex")
        return VertexRows(EncodedRows(path), NpyRows(folder / f"{cam}.K.npy"), NpyRows(folder / f"{cam}.T_bev_cam.npy"))
    return EncodedRows(path)


def read_field(folder: str | Path, field: str, codec: str) -> np.ndarray:
    """All rows of a shard's field, as one array."""
    if codec == "npy":
        return np.load(Path(folder) / stored_name(field, codec))
    rows = open_field(folder, field, codec)
    return np.stack([rows[i] for i in range(len(rows))]) if len(rows) else np.zeros(rows.shape, rows.dtype)
