"""The robot from its model, checked against MuJoCo: its mask in each camera against the simulator's geom
segmentation, its BEV layer against the simulator's depth of the robot, and the observed channel against the
cameras' frusta; both robots, under `official` and moved cameras and layout."""

import numpy as np
import pytest

from dexbev.align.frames import roi_frame
from dexbev.data.checks import load_dataset_config
from dexbev.data.robot_layer import RobotMasking, _window, robot_mask, scene_bev
from dexbev.geometry import BevGrid, CameraView, aligned_vertex_map, invert_transform
from dexbev.geometry.mesh import mesh_depth

GRID = BevGrid(extent=0.6, resolution=128, z_min=-0.05, z_max=1.0, fill=1)
ROI = {"center": [0.0, 0.0, 0.95], "size": [0.8, 0.8, 0.3]}


@pytest.fixture(scope="module", params=["panda", "ur5e"])
def frames(request):
    """Three states along a scripted reach-and-grasp of each robot: (robot, obs, {camera: segmented frame})."""
    from dexbev.sim.benchmark import BenchmarkEnv

    env = BenchmarkEnv("lift", request.param, render_meshes=None)  # MuJoCo's own meshes are the reference
    robot_geom = env.robot_geoms()
    out = []
    for seed, condition, steps in [(5000, "official", 10), (5001, "camera+layout", 30), (5002, "camera", 45)]:
        obs = env.reset(seed, condition)
        for t in range(steps):
            action = np.zeros(env.env.action_dim)
            action[2], action[-1] = (-0.5 if t < 20 else 0.3), (1.0 if t > 25 else -1.0)
            obs, _ = env.step(action)
        rendered = {c: env._renderer.render(env.data, c, segmentation=True) for c in env.cameras}
        out.append((env.robot, obs, {c: (f, robot_geom[f.segmentation]) for c, f in rendered.items()}))
    return out


@pytest.mark.parametrize("px", [1, 2, 4])
def test_the_masks_neighbourhood_extremes_are_scipys_filters(px):
    from scipy import ndimage

    rng = np.random.default_rng(px)
    a = np.where(rng.random((37, 23)) > 0.7, rng.random((37, 23)), np.inf).astype(np.float32)
    np.testing.assert_array_equal(_window(a, px, np.minimum), ndimage.minimum_filter(a, 2 * px + 1, mode="nearest"))
    b = np.where(np.isfinite(a), a, -np.inf)
    np.testing.assert_array_equal(_window(b, px, np.maximum), ndimage.maximum_filter(b, 2 * px + 1, mode="nearest"))


def test_the_robot_mask_from_forward_kinematics_matches_mujocos_segmentation(frames):
    counts = {}
    for robot, obs, cams in frames:
        vertices, faces = robot.surface(obs["joint_positions"], obs["gripper"])
        for cam, (frame, seg) in cams.items():
            T_cam_base = invert_transform(frame.T_world_cam) @ obs["T_world_base"]
            robot_depth = mesh_depth(vertices, faces, frame.K, T_cam_base, frame.depth.shape)
            mask = robot_mask(frame.depth, robot_depth, RobotMasking(margin_px=0))
            c = counts.setdefault(cam, np.zeros(3))
            c += [(mask & seg).sum(), seg.sum(), mask.sum()]
            # Where both see the robot, the rendered depth of the model is the simulator's depth.
            both = mask & seg
            if both.sum() > 20:
                assert np.median(np.abs(robot_depth[both] - frame.depth[both])) < 0.01
    for cam, (hit, truth, predicted) in counts.items():
        assert truth > 200, f"{cam}: the robot should be in view"
        assert hit / truth > 0.97, f"{cam}: the mask finds {hit / truth:.1%} of the robot's pixels"
        assert hit / predicted > 0.8, f"{cam}: {hit / predicted:.1%} of the mask is the robot"


def _window3(a: np.ndarray, reduce) -> np.ndarray:
    """``reduce`` over each cell's 3x3 neighbourhood (edges padded with the cell's own values)."""
    p = np.pad(a, 1, mode="edge")
    stack = [p[1 + dy : p.shape[0] - 1 + dy, 1 + dx : p.shape[1] - 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)]
    return reduce(np.stack(stack), axis=0)


def _views(obs, T_bev_world):
    return [
        CameraView(obs["images"][c], obs["depth"][c], obs["K"][c], T_bev_world @ obs["T_world_cam"][c], c)
        for c in obs["images"]
    ]


def test_no_robot_pixel_reaches_the_scene_layer_and_the_robot_layer_holds_the_robot(frames):
    T_bev_world = invert_transform(roi_frame(ROI))
    tally = np.zeros(2, int)  # cells where the plain BEV shows a robot point, and those the scene layer keeps
    for robot, obs, cams in frames:
        T_bev_base = T_bev_world @ obs["T_world_base"]
        surface = robot.surface(obs["joint_positions"], obs["gripper"])
        scene = scene_bev(_views(obs, T_bev_world), GRID, surface, T_bev_base)
        plain = scene_bev(_views(obs, T_bev_world), GRID)
        top, bottom = scene.robot_top, scene.robot_bottom
        # A point anywhere in a 4.7 mm cell of a sloped link may lie above its centre's height: compare with the
        # 3x3 neighbourhood's extremes.
        top3 = _window3(np.nan_to_num(top, nan=-np.inf), np.max)
        bottom3 = _window3(np.nan_to_num(bottom, nan=np.inf), np.min)
        grown = np.isfinite(top3)
        for cam, (frame, seg) in cams.items():
            points = aligned_vertex_map(frame.depth, frame.K, T_bev_world @ frame.T_world_cam)[seg]
            row, col = GRID.cell_of(points[:, 0], points[:, 1])
            ok = (row >= 0) & (points[:, 2] >= GRID.z_min) & (points[:, 2] < GRID.z_max)
            if ok.sum() < 20:
                continue
            row, col, z = row[ok], col[ok], points[ok, 2]
            # The simulator's robot points lie in the robot layer's cells, between its bottom and top.
            assert grown[row, col].mean() > 0.98, cam
            inside = grown[row, col]
            assert np.mean(z[inside] <= top3[row, col][inside] + 0.01) > 0.98, cam
            assert np.mean(z[inside] >= bottom3[row, col][inside] - 0.01) > 0.98, cam
            # The scene layer keeps no robot point: where the simulator's robot points land, the scene is lower
            # than them (the table or the cube seen past the robot) or unobserved.
            robot_points = np.full(top.shape, -np.inf)
            np.maximum.at(robot_points, (row, col), z)
            cells = np.isfinite(robot_points) & plain.observed & (np.abs(plain.image.height - robot_points) < 0.005)
            kept = scene.observed[cells] & (scene.image.height[cells] > robot_points[cells] - 0.01)
            tally += [cells.sum(), kept.sum()]
    robot_cells, kept = tally
    assert robot_cells > 100 and kept / robot_cells < 0.01, f"{kept} of {robot_cells} robot cells kept"


def test_the_observed_channel_is_what_the_cameras_frusta_allow(frames):
    T_bev_world = invert_transform(roi_frame(ROI))
    xc, yc = GRID.cell_centers()
    heights = np.linspace(GRID.z_min, 0.3, 8)
    for robot, obs, _ in frames:
        surface = robot.surface(obs["joint_positions"], obs["gripper"])
        scene = scene_bev(_views(obs, T_bev_world), GRID, surface, T_bev_world @ obs["T_world_base"])
        seeable = np.zeros(xc.shape, bool)  # some point of the cell's column is inside some camera's frustum
        for cam in obs["images"]:
            T_cam_bev = invert_transform(T_bev_world @ obs["T_world_cam"][cam])
            K, (h, w) = obs["K"][cam], obs["images"][cam].shape[:2]
            for z in heights:
                p = np.stack([xc, yc, np.full_like(xc, z)], -1) @ T_cam_bev[:3, :3].T + T_cam_bev[:3, 3]
                with np.errstate(divide="ignore", invalid="ignore"):
                    u = K[0, 0] * p[..., 0] / p[..., 2] + K[0, 2]
                    v = K[1, 1] * p[..., 1] / p[..., 2] + K[1, 2]
                seeable |= (p[..., 2] > 0) & (u > -2) & (u < w + 1) & (v > -2) & (v < h + 1)
        # Hole filling (fill = 1) lets an observed cell reach one cell past what a camera sees.
        grown = _window3(seeable, np.max) if GRID.fill else seeable
        assert not np.any(scene.observed & ~grown), "a cell no camera can see is marked observed"
        assert (~seeable).sum() > 100  # the test means something: part of the square is out of every view


def test_views_agree_once_the_robot_is_left_out(sim_storage):
    """`bev_view_invariance`'s measure on the session's sim store (MuJoCo-rendered depth, so the calibration is
    exact): with each view's robot pixels left out, the views' BEV heights agree to well under the check's 1 cm; with
    them in, the robot seen from two sides disagrees more (the WARN `make demo` reported on sim_lift_ur5e)."""
    from dexbev.data.robot_layer import view_agreement
    from dexbev.geometry import BevGrid
    from dexbev.robots import load_robot

    _, out = sim_storage
    aligned = out["aligned"]
    grid = BevGrid.from_config(load_dataset_config("sim_lift_panda").bev)
    without = view_agreement(aligned, grid, load_robot(aligned.info.robot))
    with_robot = view_agreement(aligned, grid)
    assert without and all(p["robot_left_out"] for p in without)
    assert max(p["height_mae_m"] for p in without) < 0.003, without
    assert max(p["height_mae_m"] for p in with_robot) > max(p["height_mae_m"] for p in without), with_robot
