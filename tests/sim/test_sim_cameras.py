"""`camera_from_mujoco` against robosuite's camera_utils, and robosuite-rendered depth onto known geometry."""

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
        "Lift", robots="Panda", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, ignore_done=True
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
    # robosuite puts the principal point at W/2, H/2 (pixel corners at integers); our convention
    # (docs/design.md#conventions) puts pixel centres at integers, so the same camera's is half a pixel lower.
    np.testing.assert_allclose(K[:2, 2], K_rs[:2, 2] - 0.5)


def table_top_z(env):
    return float(env.model.mujoco_arena.table_offset[2])


def test_rendered_depth_back_projects_onto_the_table(lift_env):
    sim = lift_env.sim
    model, data = sim.model._model, sim.data._data
    with RgbdRenderer(model, W, H) as renderer:
        frame = renderer.render(data, "agentview", segmentation=True)
    P = aligned_vertex_map(frame.depth, frame.K, frame.T_world_cam)
    top = frame.segmentation == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table_visual")
    assert top.sum() > 500
    assert np.abs(P[top, 2] - table_top_z(lift_env)).max() < 1e-4


ROBOSUITE_RENDER = """
import json, os
os.environ["MUJOCO_GL"] = "egl"
import numpy as np, robosuite
from robosuite import macros
from robosuite.utils import camera_utils
from dexbev.sim import RgbdRenderer
env = robosuite.make("Lift", robots="Panda", has_renderer=False, has_offscreen_renderer=True, use_camera_obs=True,
                     camera_names=["agentview"], camera_heights=%(H)d, camera_widths=%(W)d, camera_depths=True)
obs = env.reset()
depth = camera_utils.get_real_depth_map(env.sim, obs["agentview_depth"][..., 0])
rgb = obs["agentview_image"]
if macros.IMAGE_CONVENTION == "opengl":  # robosuite's default: row 0 at the bottom
    depth, rgb = depth[::-1], rgb[::-1]
with RgbdRenderer(env.sim.model._model, %(W)d, %(H)d) as renderer:
    ours = renderer.render(env.sim.data._data, "agentview")
valid = ours.depth > 0
print(json.dumps({"depth_median": float(np.median(np.abs(ours.depth - depth)[valid])),
                  "rgb_mean": float(np.abs(ours.rgb.astype(int) - rgb.astype(int)).mean())}))
"""


def test_robosuite_rendered_images_match_ours_after_the_flip():
    """robosuite's own camera observables, flipped to OpenCV rows, match our renderer.

    Run in a fresh process: robosuite's EGL renderer and MuJoCo's cannot share one process.
    """
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", ROBOSUITE_RENDER % {"W": W, "H": H}], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    # robosuite reads the normalised depth buffer back over a 1 cm - 530 m range (about 2 mm
    # error here); unflipped, the rows would disagree by decimetres.
    assert result["depth_median"] < 3e-3, result
    assert result["rgb_mean"] < 10, result
