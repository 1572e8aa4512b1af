"""`NpyRows` reads a `.npy` file's rows (a map without the kernel's read-around): the same arrays numpy's own reader
gives, in any process, fresh and writable, and a clear error for a cut-short file."""

import pickle

import numpy as np
import pytest

from dexbev.data.cache_rows import NpyRows


@pytest.mark.parametrize(
    "array",
    [
        np.arange(5 * 4 * 4 * 3, dtype=np.uint8).reshape(5, 4, 4, 3),
        np.where(np.eye(6, 7, dtype=bool)[None].repeat(3, 0), np.float16("nan"), np.float16(1.5)),
        np.linspace(0, 1, 40, dtype=np.float32).reshape(10, 4),
        np.array([3, 1, 2], np.int32),  # one value per row
    ],
)
def test_rows_are_numpys_rows(tmp_path, array):
    path = tmp_path / "field.npy"
    np.save(path, array)
    rows = NpyRows(path)
    reference = np.load(path)
    assert len(rows) == len(reference)
    for i in (0, len(reference) - 1, len(reference) // 2):
        np.testing.assert_array_equal(rows[i], reference[i])
        assert rows[i].dtype == reference.dtype and rows[i].flags.writeable and rows[i].base is None
    again = pickle.loads(pickle.dumps(rows))  # a spawned loader worker opens its own file
    np.testing.assert_array_equal(again[1], reference[1])
    with pytest.raises(IndexError, match="row 99 out of range"):
        rows[99]


def test_a_cut_short_file_and_a_fortran_array_are_named(tmp_path):
    path = tmp_path / "vertex.npy"
    np.save(path, np.ones((4, 8, 3), np.float16))
    with path.open("r+b") as f:
        f.truncate(path.stat().st_size - 10)
    with pytest.raises(OSError, match=r"vertex\.npy: cut short \(\d+ of \d+ bytes for \(4, 8, 3\) float16\)"):
        NpyRows(path)
    fortran = tmp_path / "fortran.npy"
    np.save(fortran, np.asfortranarray(np.ones((4, 3))))
    with pytest.raises(ValueError, match="Fortran-order"):
        NpyRows(fortran)
