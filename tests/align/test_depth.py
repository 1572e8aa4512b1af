"""Depth for views without it: sim replay (against the depth recorded at generation) and a learned estimator."""

import copy

import numpy as np
import pytest
import torch

from dexbev.align.depth import load_depth_estimator, replay_depth
from dexbev.align.stage import align
from dexbev.config import replace_sections
from dexbev.data.store import DatasetInfo, StoreWriter


def _without_depth(raw, camera, root):
    """A copy of a raw store whose ``camera`` has lost its depth (as an RGB-only recording would)."""
    info = DatasetInfo.from_dict(copy.deepcopy(raw.info.to_dict()))
    info.cameras[camera]["depth"] = False
    info.cameras[camera]["depth_source"] = "none"
    info.config_hash = raw.info.config_hash + "-nodepth"
    writer = StoreWriter(root, info)
    for ep in raw:
        ep.cameras[camera].depth = None
        writer.write(ep)
    return writer.commit()


def test_replay_renders_the_depth_recorded_at_generation(sim_storage):
    _, out = sim_storage
    ep = out["raw"].read(1)
    depth, drift = replay_depth(ep, ["agentview", "robot0_eye_in_hand"])
    assert drift < 1e-5
    for cam in ("agentview", "robot0_eye_in_hand"):
        _assert_same_depth(depth[cam], ep.cameras[cam].depth)


def _assert_same_depth(a, b):
    """The replay's actions were stored as float32, so a pixel on an edge may flip: allow 1 in 10^4."""
    diff = np.abs(a - b)
    assert (diff > 1e-3).mean() < 1e-4
    assert np.percentile(diff, 99) < 1e-5


def test_aligned_stage_fills_missing_depth_by_sim_replay(sim_storage, sim_cfg, tmp_path):
    _, out = sim_storage
    raw = _without_depth(out["raw"], "agentview", tmp_path / "raw")
    cfg = replace_sections(
        sim_cfg,
        alignment={**dict(sim_cfg.alignment), "depth": {**dict(sim_cfg.alignment.depth), "missing": "sim_replay"}},
    )
    aligned = align(cfg, raw, tmp_path / "aligned", progress=False)
    assert aligned.info.cameras["agentview"]["depth_source"] == "sim_replay"
    ep = aligned.read(0)
    _assert_same_depth(ep.cameras["agentview"].depth, out["raw"].read(0).cameras["agentview"].depth)
    assert ep.meta["depth"]["mode"] == "sim_replay"


@pytest.fixture
def plane_weights(tmp_path):
    """Weights of the tests' one-layer estimator: zero filter, bias 0.85 m (a plane 0.85 m away)."""
    conv = torch.nn.Conv2d(3, 1, kernel_size=1)
    with torch.no_grad():
        conv.weight.zero_()
        conv.bias.fill_(0.85)
    path = tmp_path / "plane.pt"
    torch.save(conv.state_dict(), path)
    return path


def test_estimator_loads_local_weights_and_fills_depth(sim_storage, sim_cfg, tmp_path, plane_weights):
    _, out = sim_storage
    raw = _without_depth(out["raw"], "agentview", tmp_path / "raw")
    estimator = {"class": "tests.helpers:PlaneDepthEstimator", "weights": str(plane_weights), "options": {}}
    cfg = replace_sections(
        sim_cfg,
        alignment={
            **dict(sim_cfg.alignment),
            "depth": {**dict(sim_cfg.alignment.depth), "missing": "estimator", "estimator": estimator},
        },
    )
    aligned = align(cfg, raw, tmp_path / "aligned", progress=False)
    depth = aligned.read(0).cameras["agentview"].depth
    np.testing.assert_allclose(depth, 0.85, atol=1e-6)
    assert aligned.info.cameras["agentview"]["depth_source"] == "estimator"


def test_estimator_never_downloads(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing is downloaded"):
        load_depth_estimator({"class": "tests.helpers:PlaneDepthEstimator", "weights": str(tmp_path / "missing.pt")})
    with pytest.raises(ValueError, match="'no.such.module' is not found on the Python path"):
        load_depth_estimator({"class": "no.such.module:Net", "weights": "x"})
