"""`camera_from_mujoco` against robosuite's camera_utils, and robosuite-rendered depth onto known geometry."""

import dexbev.sim  # noqa: F401  (headless GL first)
import mujoco
import numpy as np
import pytest

from dexbev.geometry import aligned_vertex_map
from dexbev.sim import RgbdRenderer, camera_from_mujoco

W, H = 160, 120


@pytest.fixture(scope="module")
def lift_env():
    import robosuite

    env = robosuite.make(
        "Lift", robots="Panda", has_renderer=False, has_offscreen_renderer=True, use_camera_obs=True,
        camera_names=["agentview", "frontview"], camera_heights=H, camera_widths=W, camera_depths=True,
        ignore_done=True,
    )
    env.reset()
    yield env
    env.close()


@pytest.mark.parametrize("camera", ["agentview", "frontview", "robot0_eye_in_hand"])
def test_camera_from_mujoco_agrees_with_robosuite_camera_utils(lift_env, camera):
    from robosuite.utils import camera_utils

    sim = lift_env.sim
    K, T_world_cam = camera_from_mujoco(sim.model._model, sim.data._data, camera, W, H)
    K_rs = camera_utils.get_camera_intrinsic_matrix(sim, camera, H, W)
    T_rs = camera_utils.get_camera_extrinsic_matrix(sim, camera)
    np.testing.assert_allclose(T_world_cam, T_rs, atol=1e-9)
    np.testing.assert_allclose(K[[0, 1], [0, 1]], K_rs[[0, 1], [0, 1]])
    # robosuite puts the principal point at W/2, H/2 (pixel corners at integers); DESIGN.md puts
    # pixel centres at integers, so the same camera has its principal point half a pixel lower.
    np.testing.assert_allclose(K[:2, 2], K_rs[:2, 2] - 0.5)


def table_top_z(env):
    return float(env.model.mujoco_arena.table_offset[2])


def test_robosuite_depth_back_projects_onto_the_table(lift_env):
    from robosuite import macros
    from robosuite.utils import camera_utils

    sim = lift_env.sim
    # robosuite renders without making its GL context current; other renderers in this process
    # (ours, in other tests) may have switched it.
    sim._render_context_offscreen.gl_ctx.make_current()
    obs = lift_env._get_observations(force_update=True)
    depth = camera_utils.get_real_depth_map(sim, obs["agentview_depth"][..., 0])
    rgb = obs["agentview_image"]
    if macros.IMAGE_CONVENTION == "opengl":  # robosuite's default: row 0 at the bottom
        depth, rgb = depth[::-1], rgb[::-1]
    K, T_world_cam = camera_from_mujoco(sim.model._model, sim.data._data, "agentview", W, H)
    P = aligned_vertex_map(depth.astype(np.float32), K, T_world_cam)
    # Segment the table top through our own renderer of the same model, and compare depth too.
    model, data = sim.model._model, sim.data._data
    with RgbdRenderer(model, W, H) as renderer:
        ours = renderer.render(data, "agentview", segmentation=True)
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table_visual")
    top = ours.segmentation == table
    assert top.sum() > 500
    # robosuite reads the normalised depth buffer back over a 1 cm - 530 m range, which costs it
    # about 2 mm here; object edges differ by a pixel. Our renderer's metric depth is exact.
    err_rs = np.abs(P[top, 2] - table_top_z(lift_env))
    assert np.percentile(err_rs, 95) < 2.5e-3
    P_ours = aligned_vertex_map(ours.depth, ours.K, ours.T_world_cam)
    assert np.abs(P_ours[top, 2] - table_top_z(lift_env)).max() < 1e-4
    assert np.median(np.abs(ours.depth - depth)[ours.depth > 0]) < 3e-3
