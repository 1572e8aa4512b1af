"""How a BEV cache shard stores its fields: the small ones as ``.npy`` rows, the images and maps encoded row by row.

    <field>.npy    the rows as they are, memory-mapped by the loader (proprio, actions, K, T_bev_cam, ids: small)
    <field>.rows   one encoded blob per row after a header (``ROWS_MAGIC``, a JSON line with the codec, the row's
                   dtype and shape, then the blobs' end offsets as int64): read with one ``pread`` per row

The codecs (``codec_of`` picks one from the field's name, dtype and size):

* ``u8_zstd``: uint8 images, zstd (level 3) of the raw bytes (lossless). On the cache's 128² renders it is 3-15%
  smaller than PNG at zlib level 1 and decodes 5x faster (0.08 against 0.5 ms), which training pays every sample;
* ``f16_zstd``: float16 maps (BEV height, the robot layer), zstd of the bytes split into their high and low halves,
  which turns NaN holes and smooth surfaces into long runs (lossless);
* ``depth_zstd``: a camera's vertex map ``<cam>.vertex``, stored as the depth it was lifted from
  (``<cam>.depth.rows``: uint16 steps of ``DEPTH_STEP_M``, 0 where there is none, differenced along each row and
  split into byte planes, then zstd: 27-35% smaller than a 16-bit PNG and 2-3x faster to decode) and lifted again
  on read with the shard's ``<cam>.K`` and ``<cam>.T_bev_cam``, as ``dexbev.data.cache.view_sample`` lifts a live
  frame. The depth's quantum (0.25 mm: at most 0.125 mm along the ray) is finer than the float16 vertex map it
  replaces (0.5-2 mm spacing at 0.5-4 m), and the vertex map comes back as float16 as before.

Every decoder is independent of the process that wrote the file, so a shard reads the same on any machine.
"""

from __future__ import annotations

import json
import mmap
import os
from pathlib import Path

import numpy as np

ROWS_MAGIC = b"DEXBEV-ROWS/1\n"
#: The depth quantum of ``depth_zstd`` (uint16: depths up to 16.38 m; farther ones are stored as holes).
DEPTH_STEP_M = 0.00025
#: Rows smaller than this stay ``.npy`` (encoding them saves nothing worth a decode).
MIN_ENCODED_BYTES = 4096


def codec_of(field: str, dtype: str, shape: tuple[int, ...]) -> str:
    """How a cache field is stored: ``npy``, ``u8_zstd``, ``f16_zstd`` or ``depth_zstd``."""
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if field.endswith(".vertex"):
        return "depth_zstd"
    if size < MIN_ENCODED_BYTES:
        return "npy"
    if dtype == "uint8":
        return "u8_zstd"
    if dtype == "float16":
        return "f16_zstd"
    return "npy"


def stored_name(field: str, codec: str) -> str:
    """The file a field's rows are in."""
    if codec == "npy":
        return f"{field}.npy"
    if codec == "depth_zstd":
        return f"{field.removesuffix('.vertex')}.depth.rows"
    return f"{field}.rows"


# -- writing --------------------------------------------------------------------------------------------------------


def write_field(folder: Path, field: str, codec: str, rows: np.ndarray) -> None:
    """Write a field's rows (for ``depth_zstd``, the (n, h, w) depth in metres) to its file in ``folder``."""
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


def _zstd(data: bytes) -> bytes:
    import zstandard

    return zstandard.ZstdCompressor(level=3).compress(data)


def _byte_planes(row: np.ndarray) -> bytes:
    """A 2-byte array's bytes as two planes, low bytes then high bytes (little-endian on any machine): runs a byte
    stream compressor finds."""
    little = np.ascontiguousarray(row, row.dtype.newbyteorder("<"))
    return np.ascontiguousarray(little.view(np.uint8).reshape(-1, 2).T).tobytes()


def _u8_zstd(image: np.ndarray) -> bytes:
    return _zstd(np.ascontiguousarray(image, np.uint8).tobytes())


def _f16_zstd(row: np.ndarray) -> bytes:
    return _zstd(_byte_planes(np.asarray(row, np.float16)))


def quantise_depth(depth: np.ndarray) -> np.ndarray:
    """Depth in metres as ``depth_zstd``'s uint16 steps (0: no depth, or beyond the range)."""
    steps = np.round(np.nan_to_num(np.asarray(depth, np.float64), nan=0.0) / DEPTH_STEP_M)
    return np.where((steps >= 1) & (steps <= 65535), steps, 0).astype(np.uint16)


def _depth_zstd(depth: np.ndarray) -> bytes:
    steps = quantise_depth(depth)
    return _zstd(_byte_planes(np.diff(steps, axis=-1, prepend=np.uint16(0))))  # uint16 wraps: exact


_ENCODERS = {"u8_zstd": _u8_zstd, "f16_zstd": _f16_zstd, "depth_zstd": _depth_zstd}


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
        import zstandard

        try:
            data = zstandard.ZstdDecompressor().decompress(self.blob(row))
        except zstandard.ZstdError as err:
            raise OSError(f"{self.path}: row {row} does not decode ({err}): a damaged file") from err
        if self.codec == "u8_zstd":
            return _rows_of(data, np.uint8, self.shape[1:], self.path, row).copy()  # writable, as a .npy row is
        planes = _rows_of(data, np.uint8, (2, int(np.prod(self.shape[1:]))), self.path, row)
        bits = np.empty((planes.shape[1], 2), np.uint8)
        bits[:, 0], bits[:, 1] = planes[0], planes[1]  # low, high byte planes
        if self.codec == "f16_zstd":
            return bits.view("<f2").astype(np.float16, copy=False).reshape(self.shape[1:])
        steps = np.cumsum(bits.view("<u2").reshape(self.shape[1:]), axis=-1, dtype=np.uint16)
        depth = steps.astype(np.float32) * np.float32(DEPTH_STEP_M)
        depth[steps == 0] = np.nan
        return depth

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_fd": None, "_pid": None}

    def __del__(self, _getpid=os.getpid, _close=os.close):  # bound here: at exit the module's ``os`` may be gone
        if getattr(self, "_fd", None) is not None and self._pid == _getpid():  # a forked copy's fd is its parent's
            _close(self._fd)


def _rows_of(data: bytes, dtype, shape, path: str, row: int) -> np.ndarray:
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if len(data) != size:
        raise OSError(f"{path}: row {row} decodes to {len(data)} bytes, not a {shape} {np.dtype(dtype)} row")
    return np.frombuffer(data, dtype).reshape(shape)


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
        if key not in self._rays:  # one camera: one K, mostly
            self._rays = {key: pixel_rays(K.astype(np.float64), *depth.shape).astype(np.float32)}
        # float32 arithmetic, rounded to float16: within a float16 step of the float64 lift (its finest is 0.06 mm)
        rays = self._rays[key] @ T[:3, :3].T.astype(np.float32)
        rays *= depth[..., None]
        rays += T[:3, 3].astype(np.float32)
        return to_float16(rays)  # NaN depth: NaN vertex


def to_float16(array: np.ndarray) -> np.ndarray:
    """``array.astype(np.float16)``, by torch's vectorised conversion (the same rounding, 20x faster than numpy's)."""
    import torch

    return torch.from_numpy(np.ascontiguousarray(array, np.float32)).half().numpy()


def files_held(reader) -> int:
    """The files a row reader of ``open_field`` keeps open once it has read: one, or three for ``VertexRows``."""
    return 3 if isinstance(reader, VertexRows) else 1


def ensure_open_files(needed: int, where: str) -> None:
    """Make room for ``needed`` more open files in this process: its soft limit raised as far as the hard limit
    allows (a reader keeps its file open, and a suite's caches hold thousands of files, past the common default of
    1024), or an error that says what to raise."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    fds = Path("/proc/self/fd")
    want = (len(os.listdir(fds)) if fds.is_dir() else 64) + int(needed) + 256  # 256: everything else the run opens
    if soft == resource.RLIM_INFINITY or soft >= want:
        return
    raised = want if hard == resource.RLIM_INFINITY else min(hard, want)
    resource.setrlimit(resource.RLIMIT_NOFILE, (raised, hard))
    if raised < want:
        raise OSError(
            f"{where}: reads {needed} files at once, and this process may open {hard} (the hard limit on open files): "
            f"raise it to at least {want} (ulimit -Hn, or LimitNOFILE= for a service) or train on fewer caches"
        )


def open_field(folder: str | Path, field: str, codec: str):
    """A row reader of a shard's field (``rows[i]`` -> ndarray, ``len(rows)``): ``NpyRows``, ``EncodedRows`` or
    ``VertexRows``."""
    folder = Path(folder)
    path = folder / stored_name(field, codec)
    if codec == "npy":
        return NpyRows(path)
    if codec == "depth_zstd":
        cam = field.removesuffix(".vertex")
        return VertexRows(EncodedRows(path), NpyRows(folder / f"{cam}.K.npy"), NpyRows(folder / f"{cam}.T_bev_cam.npy"))
    return EncodedRows(path)


def read_field(folder: str | Path, field: str, codec: str) -> np.ndarray:
    """All rows of a shard's field, as one array."""
    if codec == "npy":
        return np.load(Path(folder) / stored_name(field, codec))
    rows = open_field(folder, field, codec)
    return np.stack([rows[i] for i in range(len(rows))]) if len(rows) else np.zeros(rows.shape, rows.dtype)
