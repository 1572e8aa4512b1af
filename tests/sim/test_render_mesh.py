"""The renderer's lighter meshes draw the same scene as the full ones (MuJoCo's own full-mesh render is the
reference), and leave the simulated model alone."""

import mujoco
import numpy as np
import pytest

from dexbev.sim import render_mesh
from dexbev.sim.render_check import compare_render_meshes
from dexbev.sim.render_mesh import RENDER_MESHES, RenderMeshes, render_meshes_named, render_model, scene_faces


@pytest.mark.parametrize("robot", ["panda", "kinova3"])
def test_light_meshes_match_the_full_render_on_the_robot(robot):
    c = compare_render_meshes("lift", robot, seeds=(7100, 7101), every=20)
    depth_within, iou = c.worst()
    assert len(c.agreements) >= 8 and max(a.robot_pixels for a in c.agreements) > 500
    assert depth_within >= 0.99, f"{robot}: only {depth_within:.2%} of the robot's pixels within 5 mm"
    assert iou >= 0.98
    assert c.faces_light < 0.4 * c.faces_full


def test_the_simulated_model_is_untouched_and_textured_meshes_keep_their_faces():
    from dexbev.sim.benchmark import BenchmarkEnv

    with BenchmarkEnv("lift", "panda") as env:
        m = env.model
        before = {k: getattr(m, k).copy() for k in ("mesh_vert", "mesh_face", "mesh_facenum", "mesh_vertnum")}
        light = render_model(m, RENDER_MESHES)
        for key, value in before.items():
            np.testing.assert_array_equal(getattr(m, key), value, err_msg=key)
        assert scene_faces(light) < 0.4 * scene_faces(m)
        textured = render_mesh._textured_meshes(m)
        for i in textured:
            assert light.mesh_facenum[i] == m.mesh_facenum[i]
        # every decimated mesh lies inside its original's bounding box (give or take 1 mm) and keeps its addresses
        for i in range(m.nmesh):
            nv = light.mesh_vertnum[i]
            v = light.mesh_vert[light.mesh_vertadr[i] : light.mesh_vertadr[i] + nv]
            full = m.mesh_vert[m.mesh_vertadr[i] : m.mesh_vertadr[i] + m.mesh_vertnum[i]]
            assert light.mesh_vertadr[i] == m.mesh_vertadr[i] and light.mesh_faceadr[i] == m.mesh_faceadr[i]
            assert (v >= full.min(0) - 1e-3).all() and (v <= full.max(0) + 1e-3).all()
            faces = light.mesh_face[light.mesh_faceadr[i] : light.mesh_faceadr[i] + light.mesh_facenum[i]]
            assert faces.min() >= 0 and faces.max() < nv
        assert render_model(m, None) is m


def test_decimated_meshes_are_cached_on_disk(tmp_path, monkeypatch):
    import sys

    from dexbev.sim.benchmark import BenchmarkEnv
    from dexbev.sim.cameras import RgbdRenderer

    monkeypatch.setenv("DEXBEV_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(render_mesh, "_SCENES", {})
    budget = RenderMeshes(face_ratio=0.3, min_faces=500)
    with BenchmarkEnv("lift", "ur5e", render_meshes=None) as env:
        first = render_mesh.decimated_meshes(env.model, budget)
        assert first and len(list((tmp_path / "meshes").glob("*.npz"))) == len(first)
        monkeypatch.setattr(render_mesh, "_SCENES", {})
        monkeypatch.setitem(sys.modules, "open3d", None)  # importing it now fails: every mesh must come from disk
        again = render_mesh.decimated_meshes(env.model, budget)
        assert again.keys() == first.keys()
        for i in first:
            np.testing.assert_array_equal(again[i][0], first[i][0])
            np.testing.assert_array_equal(again[i][1], first[i][1])
        # a renderer on the light meshes renders the same cameras at the same size
        with RgbdRenderer(env.model, 32, 24, budget) as renderer:
            env.reset(3)
            frame = renderer.render(env.data, "agentview")
            assert frame.rgb.shape == (24, 32, 3) and (frame.depth > 0).mean() > 0.5
        assert isinstance(env.model, mujoco.MjModel)


def test_a_bad_choice_or_budget_is_named():
    assert render_meshes_named("full") is None and render_meshes_named("light") is RENDER_MESHES
    expected = r"conf/generate.yaml: render_meshes: 'fast' is not one of \['full', 'light'\]"
    with pytest.raises(ValueError, match=expected):
        render_meshes_named("fast", "conf/generate.yaml: render_meshes")
    with pytest.raises(ValueError, match="face_ratio"):
        RenderMeshes(face_ratio=0.0)
