"""The demo generator writes a LeRobot v3.0 dataset that reloads offline and round-trips its calibration."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from dexbev.config import load_config
from dexbev.sim.benchmark import BenchmarkEnv
from dexbev.sim.generate import generate


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("datasets")
    cfg = load_config(
        "generate",
        ["task=lift", "robot=panda", "condition=camera", "n_episodes=2", "image_size=[48,48]", f"out_dir={out}"],
    )
    return generate(cfg)


def test_dataset_reloads_offline_with_lerobot(dataset):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("dexbev/lift_panda_camera", root=dataset)
    episodes = [json.loads(line) for line in (dataset / "meta" / "dexbev_episodes.jsonl").read_text().splitlines()]
    kept = [e for e in episodes if e["kept"]]
    assert ds.num_episodes == 2 and ds.num_frames == sum(e["steps"] for e in kept)
    assert all(e["success"] and e["perturbation"]["camera"] is not None for e in kept)
    frame = ds[0]
    assert frame["task"] == "lift the red cube"
    assert tuple(frame["observation.images.agentview"].shape) == (3, 48, 48)
    assert tuple(frame["observation.depth.robot0_eye_in_hand"].shape) == (48, 48)
    last = ds[kept[0]["steps"] - 1]
    assert bool(last["next.success"]) and not bool(frame["next.success"])
    assert not (dataset / "images").exists()


def test_calibration_depth_and_images_round_trip(dataset):
    episodes = [json.loads(line) for line in (dataset / "meta" / "dexbev_episodes.jsonl").read_text().splitlines()]
    first = next(e for e in episodes if e["kept"])
    table = pq.read_table(sorted((dataset / "data").rglob("*.parquet"))[0]).to_pydict()
    with BenchmarkEnv("lift", "panda", image_size=(48, 48)) as env:
        obs = env.reset(first["seed"], "camera")  # the recorded seed reproduces the first frame
    assert env.perturbation.to_dict() == first["perturbation"]
    for cam in ("agentview", "robot0_eye_in_hand"):
        np.testing.assert_array_equal(np.array(table[f"observation.camera.{cam}.K"][0]), obs["K"][cam])
        np.testing.assert_array_equal(
            np.array(table[f"observation.camera.{cam}.T_world_cam"][0]), obs["T_world_cam"][cam]
        )
        np.testing.assert_array_equal(np.array(table[f"observation.depth.{cam}"][0], np.float32), obs["depth"][cam])
    from io import BytesIO

    from PIL import Image

    png = table["observation.images.agentview"][0]["bytes"]
    np.testing.assert_array_equal(np.asarray(Image.open(BytesIO(png))), obs["images"]["agentview"])
    np.testing.assert_array_equal(
        np.array(table["observation.state"][0], np.float32), obs["joint_positions"].astype(np.float32)
    )


def test_generating_in_worker_processes_writes_the_same_dataset(dataset, tmp_path):
    cfg = load_config(
        "generate",
        [
            "task=lift",
            "robot=panda",
            "condition=camera",
            "n_episodes=2",
            "image_size=[48,48]",
            f"out_dir={tmp_path}",
            "workers=2",
        ],
    )
    parallel = generate(cfg)
    for name in ("dexbev_episodes.jsonl",):
        assert (parallel / "meta" / name).read_text() == (dataset / "meta" / name).read_text()
    one, two = _without_images(dataset), _without_images(parallel)
    assert one.num_rows == two.num_rows > 0
    for column in one.column_names:
        a, b = one[column].to_pylist(), two[column].to_pylist()
        assert a == b, column


def _without_images(root):
    return pq.read_table(next((root / "data").rglob("*.parquet"))).drop(
        ["observation.images.agentview", "observation.images.robot0_eye_in_hand"]
    )


def test_a_rerun_after_a_crash_simulates_only_the_episodes_not_yet_done(dataset, tmp_path, monkeypatch):
    import dexbev.sim.generate as gen

    overrides = ["task=lift", "robot=panda", "condition=camera", "n_episodes=2", "image_size=[48,48]"]
    cfg = load_config("generate", [*overrides, f"out_dir={tmp_path}"])
    real, simulated = gen.run_episode, []

    def crashing(env, expert, seed, condition):
        if simulated:
            raise KeyboardInterrupt  # the session ends during the second episode
        simulated.append(seed)
        return real(env, expert, seed, condition)

    monkeypatch.setattr(gen, "run_episode", crashing)
    with pytest.raises(KeyboardInterrupt):
        generate(cfg)
    root = tmp_path / "dexbev" / "lift_panda_camera"
    kept = tmp_path / "dexbev" / ".lift_panda_camera.episodes"
    assert not root.exists() and len(gen.FinishedEpisodes(kept, cfg)) == 1

    def counting(env, expert, seed, condition):
        simulated.append(seed)
        return real(env, expert, seed, condition)

    monkeypatch.setattr(gen, "run_episode", counting)
    assert generate(cfg) == root
    assert len(simulated) == 2 and simulated[0] != simulated[1]  # the rerun simulated the second seed only
    assert not kept.exists()
    name = "dexbev_episodes.jsonl"
    assert (root / "meta" / name).read_text() == (dataset / "meta" / name).read_text()
    one, two = _without_images(dataset), _without_images(root)
    assert one.num_rows == two.num_rows > 0
    for column in one.column_names:
        assert one[column].to_pylist() == two[column].to_pylist(), column


def test_kept_episodes_of_another_config_are_cleared_and_a_damaged_one_is_named(tmp_path):
    from dexbev.sim.generate import FinishedEpisodes

    def cfg(seed):
        return load_config("generate", ["task=lift", f"seed={seed}", f"out_dir={tmp_path}"])

    folder = tmp_path / ".lift.episodes"
    kept = FinishedEpisodes(folder, cfg(0))
    kept.put(3, {"frames": [{"x": np.arange(3)}], "success": True, "steps": 1})
    kept.put(4, {"frames": [{"x": np.arange(3)}], "success": False, "steps": 9})
    two_workers = load_config("generate", ["task=lift", "seed=0", f"out_dir={tmp_path}", "workers=2"])
    again = FinishedEpisodes(folder, two_workers)
    assert len(again) == 2  # workers change how it is written, not what it holds
    np.testing.assert_array_equal(again.get(3)["frames"][0]["x"], np.arange(3))
    assert again.get(4)["frames"] == [] and again.get(4)["steps"] == 9  # a dropped attempt keeps its outcome only
    assert again.get(5) is None
    (folder / "seed-0000003.pkl.z").write_bytes(b"truncated")
    with pytest.raises(RuntimeError, match=r"seed-0000003\.pkl\.z: unreadable kept episode"):
        again.get(3)
    assert len(FinishedEpisodes(folder, cfg(1))) == 0  # another seed range: what was kept is not these demos
