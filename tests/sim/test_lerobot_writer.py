"""dexbev's LeRobot writer against lerobot's own: the same episodes written both ways read back the same.

The reference is a dataset written by lerobot's ``add_frame`` / ``save_episode`` in the same test; both are read
by ``LeRobotDataset``, frame for frame, and their metadata (info, statistics, episodes) compared."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from dexbev.sim.lerobot_writer import LeRobotFrameWriter, LeRobotWriter, open_writer, uint8_image_stats

FEATURES = {
    "observation.state": {"dtype": "float32", "shape": (6,), "names": [f"j{i}" for i in range(6)]},
    "observation.gripper": {"dtype": "float32", "shape": (1,), "names": None},
    "observation.pose": {"dtype": "float64", "shape": (2, 7), "names": None},
    "observation.images.cam_a": {"dtype": "image", "shape": (24, 32, 3), "names": ["height", "width", "channels"]},
    "observation.depth.cam_a": {"dtype": "float32", "shape": (24, 32), "names": ["height", "width"]},
    "observation.depth.cam_b": {"dtype": "uint16", "shape": (24, 32), "names": ["height", "width"]},
    "action": {"dtype": "float32", "shape": (7,), "names": None},
    "next.success": {"dtype": "bool", "shape": (1,), "names": None},
}


def _episode(rng, n: int, task: str) -> list[dict]:
    """Frames as a camera driver gives them: a smooth image with noise, depth in metres and in millimetres."""
    yy, xx = np.mgrid[0:24, 0:32]
    frames = []
    for t in range(n):
        base = np.stack([xx * 7 + t, yy * 9, (xx + yy + 3 * t) % 256], axis=-1)
        image = np.clip(base + rng.integers(-6, 7, base.shape), 0, 255).astype(np.uint8)
        frames.append(
            {
                "observation.state": rng.normal(size=6).astype(np.float32),
                "observation.gripper": np.array([t / n], np.float32),
                "observation.pose": rng.normal(size=(2, 7)),
                "observation.images.cam_a": image,
                "observation.depth.cam_a": rng.uniform(0.2, 2.0, (24, 32)).astype(np.float32),
                "observation.depth.cam_b": rng.integers(0, 4000, (24, 32)).astype(np.uint16),
                "action": rng.normal(size=7).astype(np.float32),
                "next.success": np.array([t == n - 1]),
                "task": task,
            }
        )
    return frames


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Three episodes (two tasks) written by each writer, with files small enough that lerobot's rollover
    to a new data file happens."""
    rng = np.random.default_rng(3)
    episodes = [_episode(rng, 9, "lift"), _episode(rng, 14, "stack"), _episode(rng, 5, "lift")]
    out = tmp_path_factory.mktemp("writers")
    roots = {}
    for kind in ("lerobot", "dexbev"):
        writer = open_writer(kind, f"test/{kind}", out / kind, 10, FEATURES, "panda")
        meta = writer.dataset.meta if kind == "lerobot" else writer.meta
        meta.info["data_files_size_in_mb"] = 0.03  # about two episodes a file
        for frames in episodes:
            writer.save_episode([dict(f) for f in frames])
        writer.finalize()
        roots[kind] = out / kind
    return roots, episodes


def test_lerobot_reads_both_datasets_value_for_value(written):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    roots, episodes = written
    ref, ours = (LeRobotDataset(f"test/{k}", root=roots[k]) for k in ("lerobot", "dexbev"))
    assert len(ours) == len(ref) == sum(len(e) for e in episodes)
    assert ours.num_episodes == 3
    for i in range(len(ref)):
        a, b = ref[i], ours[i]
        assert a.keys() == b.keys()
        for key, value in a.items():
            if isinstance(value, torch.Tensor):
                assert value.dtype == b[key].dtype and torch.equal(value, b[key]), (i, key)
            else:
                assert value == b[key], (i, key)
    # and the pixels are the frames' own, not only lerobot's reading of them
    np.testing.assert_array_equal(
        (ours[9]["observation.images.cam_a"] * 255).round().byte().permute(1, 2, 0).numpy(),
        episodes[1][0]["observation.images.cam_a"],
    )


def test_metadata_is_lerobots(written):
    roots, _ = written
    info = {k: json.loads((roots[k] / "meta" / "info.json").read_text()) for k in roots}
    assert info["dexbev"] == info["lerobot"]
    stats = {k: json.loads((roots[k] / "meta" / "stats.json").read_text()) for k in roots}
    assert stats["dexbev"].keys() == stats["lerobot"].keys()
    for feature, by_stat in stats["lerobot"].items():
        for stat, value in by_stat.items():
            np.testing.assert_allclose(stats["dexbev"][feature][stat], value, rtol=1e-12, err_msg=f"{feature}.{stat}")
    episodes = {k: pq.read_table(sorted((roots[k] / "meta" / "episodes").rglob("*.parquet"))[0]) for k in roots}
    assert episodes["dexbev"].schema.equals(episodes["lerobot"].schema)
    for column in ("episode_index", "tasks", "length", "data/chunk_index", "data/file_index", "dataset_from_index"):
        assert episodes["dexbev"].column(column).to_pylist() == episodes["lerobot"].column(column).to_pylist()
    assert len(set(episodes["lerobot"].column("data/file_index").to_pylist())) > 1, "the rollover was not exercised"
    data = {k: sorted((roots[k] / "data").rglob("*.parquet")) for k in roots}
    assert [p.relative_to(roots["dexbev"]) for p in data["dexbev"]] == [
        p.relative_to(roots["lerobot"]) for p in data["lerobot"]
    ]
    schemas = [pq.read_schema(data[k][0]) for k in roots]
    assert schemas[0].remove_metadata().equals(schemas[1].remove_metadata())
    features = [json.loads(s.metadata[b"huggingface"])["info"]["features"] for s in schemas]
    assert features[0] == features[1]
    assert not (roots["dexbev"] / "images").exists()


def test_image_statistics_from_value_counts_are_lerobots(rng):
    from lerobot.datasets.compute_stats import get_feature_stats

    for images in (
        rng.integers(0, 256, (30, 3, 40, 50), dtype=np.uint8),
        rng.integers(100, 140, (3, 3, 9, 7), dtype=np.uint8),  # a narrow range: most bins empty
        np.full((2, 1, 4, 4), 9, np.uint8),  # a constant image
    ):
        reference = get_feature_stats(images, axis=(0, 2, 3), keepdims=True)
        fast = uint8_image_stats(images)
        assert fast.keys() == reference.keys()
        for key, value in reference.items():
            assert fast[key].dtype == value.dtype and fast[key].shape == value.shape, key
            np.testing.assert_array_equal(fast[key], value, err_msg=key)
    with pytest.raises(ValueError, match="uint8"):
        uint8_image_stats(np.zeros((2, 3, 4, 4), np.float32))


def test_a_bad_frame_names_its_episode_and_frame(tmp_path, rng):
    writer = LeRobotWriter("test/bad", tmp_path / "bad", 10, FEATURES, "panda")
    writer.save_episode(_episode(rng, 3, "lift"))
    frames = _episode(rng, 4, "lift")
    frames[2]["observation.state"] = np.zeros(5, np.float32)
    with pytest.raises(ValueError, match=r"episode 1, frame 2: .*observation\.state"):
        writer.save_episode(frames)
    with pytest.raises(ValueError, match="writer: 'fast' is not one of"):
        open_writer("fast", "test/x", tmp_path / "x", 10, FEATURES)
    assert isinstance(open_writer("lerobot", "test/y", tmp_path / "y", 10, FEATURES), LeRobotFrameWriter)
