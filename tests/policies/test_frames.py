"""The BEV frame in closed loop: ``bev.frame: table`` follows the table each observation shows, as the aligned stage
places each demo's frame, and holds between renders."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.policies.frames import bev_frame

ROOT = Path(__file__).resolve().parents[2]
ROI = {"center": [0.0, 0.0, 0.95], "size": [0.8, 0.8, 0.3]}


def test_the_table_frame_follows_each_episodes_table_and_holds_between_renders():
    from dexbev.sim.benchmark import BenchmarkEnv

    frame = bev_frame({"frame": "table", "roi": ROI, "table_camera": "agentview"})
    with pytest.raises(ValueError, match=r"the first observation needs depth\['agentview'\]"):
        frame({"depth": {}})
    with BenchmarkEnv("lift", "ur5e", image_size=(128, 128)) as env:
        for seed in (5010, 5011):
            T = frame(env.reset(seed, "layout.table_tilt"))
            rotation = env.perturbation.scene.rotation_deg
            n_true = Rotation.from_euler("xyz", rotation, degrees=True).as_matrix()[:, 2]
            assert np.degrees(np.arccos(np.clip(T[:3, 2] @ n_true, -1, 1))) < 0.5
            assert abs(n_true @ (T[:3, 3] - np.asarray(env.env.table_offset))) < 0.005
            obs, _ = env.step(np.zeros(env.env.action_dim), render=False)
            assert frame(obs) is T  # no depth between renders: the episode's frame holds


def test_a_checkpoint_runs_in_the_frame_it_was_trained_in():
    from dexbev.policies.frames import LEGACY_FRAME, trained_bev

    table = {"frame": "table", "roi": ROI, "table_camera": "agentview", "extent": 0.6}
    world = {"frame": "roi_bottom_center", "roi": ROI, "extent": 0.6}
    # a checkpoint from before checkpoints recorded their frame, in a dataset whose frame follows the table today
    assert trained_bev({}, table) == world and LEGACY_FRAME["frame"] == "roi_bottom_center"
    assert trained_bev({"bev_frame": {"frame": "table", "roi": ROI, "table_camera": "agentview"}}, table) is table
    moved = trained_bev({"bev_frame": {"frame": "table", "roi": ROI, "table_camera": "frontview"}}, world)
    assert moved == {**world, "frame": "table", "table_camera": "frontview"}
    suggested = trained_bev({"bev_frame": {"frame": "table", "roi": ROI, "table_camera": "agentview"}}, {"roi": None})
    assert suggested["roi"] == ROI  # no RoI configured: the checkpoint's own


def test_one_policy_reads_one_frame():
    from dexbev.policies.frames import frame_record

    table = {"frame": "table", "roi": ROI, "roi_origin": "configured", "table_camera": "agentview"}
    assert frame_record([table, dict(table)]) == {"frame": "table", "roi": ROI, "table_camera": "agentview"}
    assert frame_record([{"frame": "roi_bottom_center", "roi": ROI, "table_camera": None}]) == {
        "frame": "roi_bottom_center",
        "roi": ROI,
    }
    with pytest.raises(ValueError, match=r"experiment 'x': the datasets are in different BEV frames"):
        frame_record([table, {"frame": "roi_bottom_center", "roi": ROI}], "experiment 'x': ")


def test_a_deployed_table_frame_checkpoint_places_the_frame_on_the_table_it_sees(tmp_path):
    """With no T_world_bev, a checkpoint trained in a frame that follows the table fits it to each observation: within
    5 mm and 0.5 deg of the simulator's own table under the layout, and the chunk is the one that frame given
    explicitly gives. A world-frame checkpoint still needs one."""
    import torch

    from dexbev.policies import load
    from dexbev.policies.flow.deployed import BadObservation
    from dexbev.serve import bev_frame_of
    from dexbev.sim.benchmark import BenchmarkEnv, deploy_observation

    committed = ROOT / "checkpoints" / "run8" / "result_dexbev" / "checkpoint.pt"  # trained in the world frame
    state = torch.load(committed, weights_only=True)
    assert "bev_frame" not in state and bev_frame_of("sim_lift_panda_100", committed) is not None  # legacy: world
    state["bev_frame"] = {"frame": "table", "roi": ROI, "table_camera": "agentview"}
    checkpoint = tmp_path / "table.pt"
    torch.save(state, checkpoint)
    assert bev_frame_of("sim_lift_panda_100", checkpoint) is None  # placed on the table each observation shows
    policy = load(checkpoint, "panda", seed=3)
    with BenchmarkEnv("lift", "panda", image_size=(128, 128)) as env:
        for seed in (5020, 5021):
            raw = deploy_observation(env.reset(seed, "camera+layout"), env.robot)
            out = policy.act(raw)
            T = out["T_world_bev"]
            n_true = Rotation.from_euler("xyz", env.perturbation.scene.rotation_deg, degrees=True).as_matrix()[:, 2]
            assert np.degrees(np.arccos(np.clip(T[:3, 2] @ n_true, -1, 1))) < 0.5
            assert abs(n_true @ (T[:3, 3] - np.asarray(env.env.table_offset))) < 0.005
            given = load(checkpoint, "panda", T_world_bev=T, seed=3)
            policy.reset(3)
            np.testing.assert_allclose(policy.act(raw)["actions"], given.act(raw)["actions"], atol=1e-6)
        raw["depth"] = {k: v for k, v in raw["depth"].items() if k != "agentview"}
        with pytest.raises(BadObservation, match=r"camera 'agentview': missing depth"):
            policy.act(raw)
        with pytest.raises(BadObservation, match="no BEV frame"):
            load(committed, "panda").act(raw)


def _looking_down(depth_m: float) -> dict:
    """An observation of a camera 1.5 m up looking straight down (OpenCV axes), its depth map ``depth_m``."""
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 31.5], [0, 0, 1]])
    T_world_cam = np.eye(4)
    T_world_cam[:3, :3], T_world_cam[:3, 3] = np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1.5]
    depth = np.full((64, 64), depth_m, np.float32)
    return {"depth": {"agentview": depth}, "K": {"agentview": K}, "T_world_cam": {"agentview": T_world_cam}}


def test_a_view_the_arm_blocks_keeps_the_episodes_table_and_a_new_episode_must_see_its_own():
    """And an episode's first observation is rendered for the frame, whatever the policy reads."""
    from dexbev.policies.frames import needs_view, start_episode

    frame = bev_frame({"frame": "table", "roi": ROI, "table_camera": "agentview"})
    assert needs_view(frame)  # a policy that reads no image still has the cameras rendered for its frame
    T = frame(_looking_down(1.5 - 0.8))  # the table top 0.7 m below the camera
    assert not needs_view(frame)
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.0, 0.8], atol=1e-6)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=1e-9)
    blocked = _looking_down(0.1)  # something 10 cm before the lens fills the view: no table point
    assert frame(blocked) is T
    start_episode(frame)
    assert needs_view(frame)
    with pytest.raises(ValueError, match=r"the episode's first 'agentview' view: fit_plane: only 0 valid points"):
        frame(blocked)
    np.testing.assert_allclose(frame(_looking_down(1.5 - 0.75))[:3, 3], [0.0, 0.0, 0.75], atol=1e-6)
