"""The table plane as a camera sees it, and the BEV frame that follows it: against a closed-form plane, and against
the simulator's own table pose under the benchmark's layout draw (the table moved by up to 10 cm and 5 deg)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.align.frames import roi_frame
from dexbev.align.table import fit_plane, plane_frame, table_frame

ROI = {"center": [0.0, 0.0, 0.95], "size": [0.8, 0.8, 0.3]}


def test_a_noisy_tilted_plane_among_clutter_is_found(rng):
    R = Rotation.from_euler("xy", [3.0, -4.0], degrees=True).as_matrix()
    table = np.c_[rng.uniform(-0.4, 0.4, (4000, 2)), rng.normal(0, 0.001, 4000)] @ R.T + [0.05, -0.02, 0.81]
    clutter = rng.uniform([-0.5, -0.5, 0.8], [0.5, 0.5, 1.2], (800, 3))
    n, d, inliers = fit_plane(np.r_[table, clutter, np.full((10, 3), np.nan)], distance=0.005)
    assert np.degrees(np.arccos(n @ R[:, 2])) < 0.1 and n[2] > 0
    assert abs(n @ [0.05, -0.02, 0.81] + d) < 5e-4
    assert inliers[: len(table)].mean() > 0.99


def test_a_wall_that_fills_more_of_the_view_than_the_table_is_passed_over(rng):
    # A camera just above the table, a bin's side 5 cm before it: the wall has more points than the table top.
    R = Rotation.from_euler("xy", [3.0, -4.0], degrees=True).as_matrix()
    table = np.c_[rng.uniform(-0.4, 0.4, (3000, 2)), rng.normal(0, 0.001, 3000)] @ R.T + [0.0, 0.0, 0.9]
    wall = np.c_[np.full(8000, 0.397), rng.uniform(-0.4, 0.4, 8000), rng.uniform(0.87, 0.97, 8000)]
    cloud = np.r_[wall, table]
    n, _, _ = fit_plane(cloud)  # the dominant plane: the wall
    assert abs(n[0]) > 0.99
    n, d, inliers = fit_plane(cloud, max_tilt_deg=60)
    assert np.degrees(np.arccos(n @ R[:, 2])) < 0.1 and abs(n @ [0.0, 0.0, 0.9] + d) < 5e-4
    assert inliers[len(wall) :].mean() > 0.99 and inliers[: len(wall)].mean() < 0.15  # the wall where it meets it
    T = table_frame(cloud, roi_frame(ROI))  # the BEV frame takes the table, not the wall
    assert np.allclose(T[:3, 2], n)
    with pytest.raises(ValueError, match=r"no plane within 60 deg of level; the camera sees planes tilted 90 deg"):
        fit_plane(wall, max_tilt_deg=60)


def test_the_frame_sits_on_the_plane_under_the_reference():
    R = Rotation.from_euler("xyz", [2.0, -3.0, 10.0], degrees=True).as_matrix()
    n, p0 = R[:, 2], np.array([0.1, 0.2, 0.8])
    ref = roi_frame({**ROI, "yaw_deg": 10.0})
    T = plane_frame(ref, n, -n @ p0)
    assert abs(n @ (T[:3, 3] - p0)) < 1e-12 and np.allclose(T[:2, 3], ref[:2, 3])
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0) and np.allclose(T[:3, 2], n)
    assert T[:3, 0] @ ref[:3, 0] > 0.99  # x as near the reference's as the plane allows
    with pytest.raises(ValueError, match="not a table top"):
        plane_frame(ref, [1.0, 0.0, 0.2], 0.0)


def test_the_frame_follows_the_simulated_table_within_5_mm_and_half_a_degree():
    from dexbev.geometry import aligned_vertex_map
    from dexbev.sim.benchmark import BenchmarkEnv

    with BenchmarkEnv("lift", "panda", image_size=(128, 128)) as env:
        for seed in range(5000, 5006):
            obs = env.reset(seed, "camera+layout")
            cam = "agentview"
            points = aligned_vertex_map(obs["depth"][cam].astype(np.float32), obs["K"][cam], obs["T_world_cam"][cam])
            T = table_frame(points.reshape(-1, 3), roi_frame(ROI))
            scene = env.perturbation.scene  # the simulator's own draw: the table turned about its top's centre
            n_true = Rotation.from_euler("xyz", scene.rotation_deg, degrees=True).as_matrix()[:, 2]
            top = np.asarray(env.env.table_offset)  # the table top's centre after the move
            assert np.degrees(np.arccos(np.clip(T[:3, 2] @ n_true, -1.0, 1.0))) < 0.5, seed
            assert abs(n_true @ (T[:3, 3] - top)) < 0.005, seed
            assert abs(np.degrees(np.arccos(n_true[2]))) > 0.3 or abs(scene.translation_m[2]) > 0.01  # it moved


def test_the_aligned_stage_places_each_demo_on_its_table(sim_storage, tmp_path):
    """``bev.frame: table``: each episode's frame sits on the table the agentview camera saw, within 5 mm and 0.5 deg
    of the simulator's own draw (the table turned about its top's centre, the RoI's bottom centre)."""
    from dexbev.align.stage import align
    from dexbev.data.checks import load_dataset_config
    from dexbev.data.store import EpisodeStore
    from dexbev.paths import DatasetPaths
    from tests.conftest import SIM_OVERRIDES

    storage, _ = sim_storage
    cfg = load_dataset_config("sim_lift_panda", [*SIM_OVERRIDES, "bev.frame=table", "+bev.table_camera=agentview"])
    raw = EpisodeStore(DatasetPaths(storage, "sim_lift_panda").raw)
    aligned = align(cfg, raw, tmp_path / "aligned", progress=False)
    assert aligned.info.bev["frame"] == "table" and aligned.info.bev["table_camera"] == "agentview"
    pivot = roi_frame(cfg.bev.roi)[:3, 3]
    for i in range(len(aligned)):
        ep = aligned.read(i)
        T = np.asarray(ep.meta["T_world_bev"])
        scene = ep.meta["perturbation"]["scene"]
        n_true = Rotation.from_euler("xyz", scene["rotation_deg"], degrees=True).as_matrix()[:, 2]
        top = pivot + np.asarray(scene["translation_m"])
        assert np.degrees(np.arccos(np.clip(T[:3, 2] @ n_true, -1.0, 1.0))) < 0.5
        assert abs(n_true @ (T[:3, 3] - top)) < 0.005
    assert len(aligned) == len(raw)


def test_a_table_frame_needs_its_camera_and_roi():
    from dexbev.data.checks import ConfigError, load_dataset_config
    from tests.conftest import SIM_OVERRIDES

    with pytest.raises(
        ConfigError, match="bev.frame table moves a configured bev.roi onto the table that bev.table_cam"
    ):
        load_dataset_config("sim_lift_panda", [*SIM_OVERRIDES, "bev.frame=table"])
    with pytest.raises(ConfigError, match="bev.frame must be robot_base, roi_bottom_center or table, got 'tabel'"):
        load_dataset_config("sim_lift_panda", [*SIM_OVERRIDES, "bev.frame=tabel"])
