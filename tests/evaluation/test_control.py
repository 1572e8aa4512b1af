"""The action interface, before any learning (diagnostic ladder step 1): a demo's own cached chunks,
replayed open-loop through the evaluation controller from the demo's seed and perturbation, lift the cube."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.diagnostics.replay import replay_demos
from dexbev.geometry import make_transform
from dexbev.layout import pack_state
from dexbev.policies.control import ChunkTracker


def test_demo_chunks_replayed_through_the_controller_succeed(sim_storage):
    storage, _ = sim_storage
    rows = replay_demos(storage / "aligned" / "sim_lift_panda", storage / "cache" / "sim_lift_panda", progress=False)
    assert len(rows) == 2 and all(r["condition"] == "camera+layout" for r in rows)
    assert sum(r["success"] for r in rows) / len(rows) >= 0.95, rows


def _chunk(points, grip):
    q = np.tile(Rotation.identity().as_quat(), (len(points), 1, 1))
    state, _ = pack_state(np.asarray(points)[:, None], q, np.asarray(grip)[:, None])
    return state


def test_the_reference_advances_at_the_rate_and_waits_for_a_lagging_arm():
    spacing = 0.1
    chunk = _chunk([[0.01 * (m + 1), 0.0, 0.0] for m in range(16)], [0.0] * 16)  # 1 cm per chunk step along x
    T_now = make_transform(t=[0.0, 0.0, 0.0])[None]
    tracker = ChunkTracker(chunk_spacing=spacing, rate=0.05, lag_m=1.0)
    tracker.start(chunk, [0], T_now, np.zeros(1))
    a = tracker.step(T_now, np.eye(3)[None], np.zeros(1))
    assert tracker.consumed == pytest.approx(0.05)  # half a chunk step of normalised time
    np.testing.assert_allclose(a[0, :3], [0.005 / 0.05, 0.0, 0.0], atol=1e-12)  # the OSC goal sits on the reference
    assert a[0, 6] == -1.0
    slow = ChunkTracker(chunk_spacing=spacing, rate=0.05, lag_m=0.001)
    slow.start(chunk, [0], T_now, np.zeros(1))
    slow.step(T_now, np.eye(3)[None], np.zeros(1))
    slow.step(T_now, np.eye(3)[None], np.zeros(1))  # the arm has not moved: 5 mm behind, 5x the lag tolerance
    assert slow.consumed == pytest.approx(0.05 + 0.05 * 0.001 / 0.005)


def test_deltas_are_in_the_robots_base_frame():
    R_bev_base = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    chunk = _chunk([[0.0, 0.01, 0.0]] * 16, [0.0] * 16)
    tracker = ChunkTracker(chunk_spacing=0.1, rate=0.1, lag_m=1.0)
    tracker.start(chunk, [0], np.eye(4)[None], np.zeros(1))
    a = tracker.step(np.eye(4)[None], R_bev_base[None], np.zeros(1))
    np.testing.assert_allclose(a[0, :3], [0.01 / 0.05, 0.0, 0.0], atol=1e-9)  # BEV +y is the base's +x


@pytest.mark.parametrize(
    "measured, planned, before, after",
    [
        (0.48, 0.45, -1.0, -1.0),  # a half-closed start the plan keeps: stays open (a fixed 0.25 threshold would close)
        (0.0, 0.3, -1.0, 1.0),  # the plan closes: close
        (0.5, 0.45, 1.0, 1.0),  # holding the cube part-way closed: keep closing
        (0.5, 0.1, 1.0, -1.0),  # the plan releases: open
    ],
)
def test_the_gripper_command_follows_the_plan_with_hysteresis(measured, planned, before, after):
    tracker = ChunkTracker(chunk_spacing=0.1, rate=0.1, lag_m=1.0)
    tracker.reset(1)
    tracker._command[:] = before
    tracker.start(_chunk([[0.0, 0.0, 0.0]] * 16, [planned] * 16), [0], np.eye(4)[None], np.array([measured]))
    assert tracker.step(np.eye(4)[None], np.eye(3)[None], np.array([measured]))[0, 6] == after


def test_the_controller_asks_for_images_only_when_it_replans():
    from types import SimpleNamespace

    from dexbev.policies.control import ChunkController

    plans = []

    def plan(obs, T_world_bev):
        plans.append(len(plans))
        return _chunk([[0.0, 0.0, 0.0]] * 16, [0.0] * 16)

    robot = SimpleNamespace(arm_names=["right"])
    controller = ChunkController(
        robot, ["right"], lambda obs: np.eye(4), ChunkTracker(chunk_spacing=0.1, rate=0.01), 4, plan
    )
    obs = {"T_world_base": np.eye(4), "T_base_tcp": {"right": np.eye(4)}, "gripper": {"right": 0.0}}
    controller.reset(0)
    asked = []
    for _ in range(12):
        asked.append(controller.needs_images)
        controller.act(obs)
    assert asked == [True, False, False, False] * 3 and len(plans) == 3


def test_evaluation_builds_the_inputs_the_policy_trained_on(sim_storage):
    """Diagnostic ladder step 3: the inputs built live from the simulator at a demo's reset (BEV image and vertex
    map, camera images and vertex maps, proprioception) equal the cache's first sample of that demo, which went
    through ingestion, alignment and the cache build (float16 storage is the only difference)."""
    from dexbev.diagnostics.input_check import check_inputs

    storage, _ = sim_storage
    rows = check_inputs(
        storage / "aligned" / "sim_lift_panda", storage / "cache" / "sim_lift_panda", episodes=2, progress=False
    )
    names = {r["input"] for r in rows}
    assert {"bev_rgb", "bev_vertex", "bev_height", "proprio"} <= names and any(n.endswith(".vertex") for n in names), (
        names
    )
    for row in rows:
        assert "max_abs" in row, row  # same shapes
        assert row["nan_mismatch"] == 0.0, row
        tolerance = 1.0 if row["input"].endswith("rgb") else 2e-3  # one grey level; float16 at ~1 m
        assert row["max_abs"] <= tolerance, row


def test_a_bev_from_the_head_camera_alone_is_built_the_same_live(sim_storage, tmp_path):
    """`bev.cameras: [agentview]` (the head-camera-only rows): the cache's BEV leaves the wrist camera out, its grid
    says so, and the evaluation builds the same BEV live from the same camera."""
    from dexbev.data.cache import load_cache_index
    from dexbev.data.cache_build import build_cache
    from dexbev.data.checks import load_dataset_config
    from dexbev.data.store import EpisodeStore
    from dexbev.diagnostics.input_check import check_inputs
    from tests.conftest import SIM_OVERRIDES

    storage, _ = sim_storage
    cfg = load_dataset_config("sim_lift_panda", [*SIM_OVERRIDES, "+bev.cameras=[agentview]"])
    aligned = EpisodeStore(storage / "aligned" / "sim_lift_panda")
    index = build_cache(cfg, aligned, tmp_path / "cache", workers=1, progress=False)
    assert (
        index["grid"]["cameras"] == ["agentview"]
        and "cameras" not in load_cache_index(storage / "cache" / "sim_lift_panda")["grid"]
    )
    from dexbev.data.cache_rows import read_field

    head = read_field(tmp_path / "cache" / "shards" / "episode_000000", "bev_height", "f16_zstd").astype(np.float32)
    both = read_field(storage / "cache" / "sim_lift_panda" / "shards" / "episode_000000", "bev_height", "f16_zstd")
    both = both.astype(np.float32)
    seen_head, seen_both = np.isfinite(head).mean(), np.isfinite(both).mean()
    assert seen_head < seen_both  # the wrist camera's cells are gone
    rows = check_inputs(aligned.root, tmp_path / "cache", episodes=1, progress=False)
    for row in rows:
        assert row["nan_mismatch"] == 0.0, row
        assert row["max_abs"] <= (1.0 if row["input"].endswith("rgb") else 2e-3), row
    with pytest.raises(ValueError, match="not RGB-D cameras"):
        build_cache(
            load_dataset_config("sim_lift_panda", [*SIM_OVERRIDES, "+bev.cameras=[frontview]"]),
            aligned,
            tmp_path / "bad",
        )


def test_an_evaluation_needs_no_aligned_store_where_the_roi_is_configured(sim_storage, sim_cfg, tmp_path):
    """A committed checkpoint is evaluated on a fresh machine without its demos: with no aligned store, the BEV frame
    comes from the config, the same record the alignment stage wrote; a suggested RoI needs the store and says so."""
    from omegaconf import OmegaConf

    from dexbev.evaluation.runner import bev_frame_for

    storage, _ = sim_storage
    written = bev_frame_for(sim_cfg, storage / "aligned" / "sim_lift_panda")
    assert written["roi_origin"] == "configured"
    assert bev_frame_for(sim_cfg, tmp_path / "no_store") == written
    suggested = OmegaConf.merge(sim_cfg, {"bev": {"roi": "suggest"}})
    with pytest.raises(FileNotFoundError, match="sim_lift_panda.*build the dataset's aligned stage"):
        bev_frame_for(suggested, tmp_path / "no_store")
