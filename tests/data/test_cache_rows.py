"""The cache's encoded rows (`dexbev.data.cache_rows`): images and float16 maps come back bit for bit, a vertex map
stored as its depth comes back within the depth's quantum of the float32 lift (no worse than the float16 vertex map
the cache stored before), and a damaged file is named."""

import numpy as np
import pytest

from dexbev.data.cache_rows import DEPTH_STEP_M, EncodedRows, codec_of, open_field, read_field, stored_name, write_field
from dexbev.geometry import aligned_vertex_map, look_at


def _images(rng, n=4, h=48, w=64) -> np.ndarray:
    yy, xx = np.mgrid[:h, :w]
    smooth = np.stack([(xx * 4) % 256, (yy * 5) % 256, (xx + yy) % 256], -1)
    return np.stack([(smooth + rng.integers(0, 8, smooth.shape)) % 256 for _ in range(n)]).astype(np.uint8)


def test_images_and_float16_maps_round_trip_bit_for_bit(tmp_path):
    rng = np.random.default_rng(0)
    rgb = _images(rng)
    assert codec_of("bev_rgb", "uint8", rgb.shape[1:]) == "u8_zstd"
    write_field(tmp_path, "bev_rgb", "u8_zstd", rgb)
    np.testing.assert_array_equal(read_field(tmp_path, "bev_rgb", "u8_zstd"), rgb)

    yy, xx = np.mgrid[:64, :64] / 64.0
    height = np.stack([0.1 + 0.02 * np.sin(6 * xx + i) * yy for i in range(5)]).astype(np.float16)  # a surface
    height[:, :10] = np.nan  # unobserved cells
    height[2] = np.nan  # a sample nothing saw
    assert codec_of("bev_height", "float16", height.shape[1:]) == "f16_zstd"
    write_field(tmp_path, "bev_height", "f16_zstd", height)
    back = read_field(tmp_path, "bev_height", "f16_zstd")
    assert back.dtype == np.float16 and back.shape == height.shape
    np.testing.assert_array_equal(back.view(np.uint16), height.view(np.uint16))  # NaNs too, bit for bit
    assert (tmp_path / "bev_height.rows").stat().st_size < 0.6 * height.nbytes
    assert codec_of("proprio", "float32", (20,)) == "npy"  # small rows stay memory-mapped


def test_a_vertex_map_stored_as_depth_is_no_worse_than_the_float16_map(tmp_path):
    rng = np.random.default_rng(1)
    h, w = 60, 80
    K = np.array([[70.0, 0, 39.5], [0, 70.0, 29.5], [0, 0, 1]])
    T = np.stack([look_at([0.9 + 0.1 * i, -0.4, 1.3], [0, 0, 0.05]) for i in range(3)])
    depth = np.stack([1.2 + 0.4 * rng.random((h, w)) for _ in range(3)]).astype(np.float32)
    depth[0, :5] = np.nan  # holes
    depth[1, 10:12] = 0.0
    depth[2, -1, -1] = 20.0  # past the quantised range: a hole, not a wrong point
    folder = tmp_path / "shard"
    folder.mkdir()
    write_field(folder, "agentview.vertex", "depth_zstd", depth)
    np.save(folder / "agentview.K.npy", np.repeat(K[None], 3, 0).astype(np.float32))
    np.save(folder / "agentview.T_bev_cam.npy", T.astype(np.float32))
    assert stored_name("agentview.vertex", "depth_zstd") == "agentview.depth.rows"
    rows = open_field(folder, "agentview.vertex", "depth_zstd")
    assert len(rows) == 3
    for i in range(3):
        truth = aligned_vertex_map(depth[i], K, T[i])  # float32, as a live frame is lifted
        truth[~(depth[i] < 16.0)] = np.nan
        new = rows[i].astype(np.float32)
        old = truth.astype(np.float16).astype(np.float32)  # what format 5 stored
        assert rows[i].dtype == np.float16 and rows[i].shape == (h, w, 3)
        np.testing.assert_array_equal(np.isnan(new), np.isnan(truth))
        err_new, err_old = np.nanmax(np.abs(new - truth)), np.nanmax(np.abs(old - truth))
        assert err_new <= err_old + DEPTH_STEP_M, (err_new, err_old)


def test_a_truncated_rows_file_is_named(tmp_path):
    write_field(tmp_path, "bev_rgb", "u8_zstd", _images(np.random.default_rng(2)))
    path = tmp_path / "bev_rgb.rows"
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(OSError, match="bev_rgb.rows: cut short"):
        EncodedRows(path)
    path.write_bytes(b"not rows")
    with pytest.raises(OSError, match="not a cache rows file"):
        EncodedRows(path)
    # A row whose bytes were overwritten: the read names the file and the row.
    write_field(tmp_path, "bev_rgb", "u8_zstd", _images(np.random.default_rng(3)))
    rows = EncodedRows(path)
    data = bytearray(path.read_bytes())
    data[rows.start + 2 : rows.start + 40] = bytes(38)
    path.write_bytes(bytes(data))
    with pytest.raises(OSError, match=r"bev_rgb.rows: row 0 (does not decode|decodes to)"):
        EncodedRows(path)[0]
