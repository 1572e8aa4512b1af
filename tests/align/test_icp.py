"""ICP refinement of extrinsics, on MuJoCo-rendered views of a box scene with known poses."""

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.spatial.transform import Rotation

from dexbev.align.icp import refine_extrinsics
from dexbev.config import conf_dir
from dexbev.sim.tabletop import orbit_camera
from tests.helpers import box_scene, render_scene

BOX = (np.array([-0.75, -0.75, -0.05]), np.array([0.75, 0.75, 1.0]))


@pytest.fixture(scope="module")
def two_views():
    cams = [orbit_camera("a", (0, 0, 0), 0, 50, 1.3, 60), orbit_camera("b", (0, 0, 0), 70, 45, 1.3, 60)]
    _, frames = render_scene(box_scene(cams, 320, 240), 320, 240)
    return frames


def _error(rng, metres=0.02, degrees=2.0):
    axis = rng.normal(size=3)
    t = rng.normal(size=3)
    E = np.eye(4)
    E[:3, :3] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.deg2rad(degrees)).as_matrix()
    E[:3, 3] = t / np.linalg.norm(t) * metres
    return E


def test_icp_recovers_a_2cm_2deg_error(two_views):
    cfg = OmegaConf.load(conf_dir() / "alignment" / "default.yaml").icp
    a, b = two_views
    rng = np.random.default_rng(7)
    for _ in range(3):
        wrong = _error(rng) @ b.T_world_cam
        views = {"a": ([a.depth], a.K, a.T_world_cam), "b": ([b.depth], b.K, wrong)}
        r = refine_extrinsics(views, "a", ["b"], cfg, BOX)["b"]
        assert r.applied and r.fitness_after > r.fitness_before
        fixed = np.asarray(r.T_correction) @ wrong
        delta = fixed @ np.linalg.inv(b.T_world_cam)
        assert np.linalg.norm(fixed[:3, 3] - b.T_world_cam[:3, 3]) < 2e-3
        assert np.rad2deg(Rotation.from_matrix(delta[:3, :3]).magnitude()) < 0.2


def test_icp_is_not_applied_when_fitness_cannot_improve(two_views):
    cfg = OmegaConf.load(conf_dir() / "alignment" / "default.yaml").icp
    a, _ = two_views
    views = {"a": ([a.depth], a.K, a.T_world_cam), "a2": ([a.depth], a.K, a.T_world_cam)}
    r = refine_extrinsics(views, "a", ["a2"], cfg, BOX)["a2"]
    assert r.fitness_before == pytest.approx(1.0)
    assert not r.applied and np.allclose(r.T_correction, np.eye(4))
