"""A LeRobot dataset written by lerobot (no joints, like a public dataset) through raw -> aligned -> inspector:
RoI suggestion by RANSAC, a manual extrinsic override, ICP, the Rerun recording and the export."""

import json

import numpy as np
import pytest
import rerun.dataframe as rrd
from scipy.spatial.transform import Rotation

from dexbev.align.inspector import write_inspection
from dexbev.align.stage import align
from dexbev.config import replace_sections
from dexbev.data.checks import load_dataset_config
from dexbev.data.export import export_lerobot
from dexbev.data.ingest import ingest
from dexbev.geometry import invert_transform
from dexbev.sim.tabletop import orbit_camera
from tests.helpers import BOXES, box_scene, render_scene, tabletop_source, write_tabletop_lerobot

#: The injected error on camera b, as a manual override would apply it (world frame).
ERROR = {"translation": [0.015, -0.01, 0.01], "rotation_deg": [1.0, -1.0, 0.5]}


@pytest.fixture(scope="module")
def tabletop(tmp_path_factory):
    root = tmp_path_factory.mktemp("tabletop")
    cams = [orbit_camera("a", (0, 0, 0), 0, 50, 1.3, 60), orbit_camera("b", (0, 0, 0), 70, 45, 1.3, 60)]
    _, frames = render_scene(box_scene(cams, 320, 240), 320, 240)
    write_tabletop_lerobot(root / "lerobot", frames)
    base = load_dataset_config("sim_lift_panda")
    cfg = replace_sections(
        base,
        name="tabletop",
        source=tabletop_source(root / "lerobot", ["a", "b"]),
        bev={**dict(base.bev), "frame": "roi_bottom_center", "roi": "suggest", "z_min": -0.05, "z_max": 1.0},
        cameras={"b": {"extrinsic_override": ERROR}},
    )
    raw = ingest(cfg, root / "raw", root / "work", progress=False)
    aligned = align(cfg, raw, root / "aligned", progress=False)
    return cfg, frames, raw, aligned, root


def test_suggested_roi_sits_on_the_floor_around_the_boxes(tabletop):
    _, _, _, aligned, _ = tabletop
    roi = aligned.info.bev["roi"]
    assert "RANSAC" in aligned.info.bev["roi_origin"]
    lo = np.array(roi["center"]) - np.array(roi["size"]) / 2
    hi = np.array(roi["center"]) + np.array(roi["size"]) / 2
    assert abs(lo[2]) < 5e-3  # its bottom is the floor plane z = 0
    for half, (x, y), _ in BOXES.values():
        assert lo[0] < x < hi[0] and lo[1] < y < hi[1] and hi[2] > 2 * half[2] - 0.01
    T_world_bev = np.array(aligned.info.episodes[0]["meta"]["T_world_bev"])
    np.testing.assert_allclose(T_world_bev[:3, 3], [roi["center"][0], roi["center"][1], lo[2]])


def test_icp_undoes_the_injected_override_error(tabletop):
    _, frames, _, aligned, _ = tabletop
    ep = aligned.read(0)
    T_bev_world = invert_transform(np.array(ep.meta["T_world_bev"]))
    truth = T_bev_world @ frames[1].T_world_cam
    got = ep.cameras["b"].T_ref_cam[0]
    assert np.linalg.norm(got[:3, 3] - truth[:3, 3]) < 2e-3
    assert np.rad2deg(Rotation.from_matrix(got[:3, :3] @ truth[:3, :3].T).magnitude()) < 0.2
    icp = ep.meta["icp"]["b"]
    assert icp["applied"] and icp["reference"] == "a" and icp["fitness_after"] > icp["fitness_before"]
    assert "b" in ep.meta["extrinsic_overrides"]
    prov = aligned.info.provenance
    assert prov["extrinsic_overrides"] == ["b"] and prov["icp"]["b"]["applied"] == 1
    # No joints in this dataset: the TCP comes from its EE field, re-expressed in the BEV frame.
    assert ep.meta["tcp_offset"]["source"].startswith("dataset ee field")


def test_inspector_recording_shows_the_aligned_scene(tabletop, tmp_path):
    cfg, _, _, aligned, _ = tabletop
    out = write_inspection(cfg, aligned, tmp_path)
    rec = rrd.load_recording(out["recording"])
    entities = {c.entity_path for c in rec.schema().component_columns()}
    for path in (
        "/world/points/a",
        "/world/points/b",
        "/world/cameras/a",
        "/world/cameras/b/image",
        "/world/tcp/right",
        "/world/tcp_trajectory/right",
        "/world/roi",
        "/bev",
        "/notes",
    ):
        assert path in entities
    table = rec.view(index="frame", contents="/world/cameras/b").select().read_all()
    translation = np.asarray(table.column("/world/cameras/b:Transform3D:translation")[0].as_py()[0])
    np.testing.assert_allclose(translation, aligned.read(0).cameras["b"].T_ref_cam[0, :3, 3], atol=1e-5)
    notes = rec.view(index=None, contents="/notes").select().read_all().to_pylist()
    assert "manual extrinsic override" in json.dumps(notes, default=str)
    assert out["overrides"] == {"b": aligned.read(0).meta["extrinsic_overrides"]["b"]}
    from PIL import Image

    assert Image.open(out["preview"]).size[0] > 600


def test_export_round_trips_through_lerobot(tabletop):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    _, _, _, aligned, root = tabletop
    out = export_lerobot(aligned, root / "export")
    ds = LeRobotDataset("dexbev/tabletop_aligned", root=out)
    ep = aligned.read(0)
    assert len(ds) == ep.n_frames
    item = ds[1]
    np.testing.assert_allclose(item["observation.camera.b.T_bev_cam"].numpy(), ep.cameras["b"].T_ref_cam[1], atol=1e-6)
    assert np.array_equal(
        (item["observation.images.a"].numpy().transpose(1, 2, 0) * 255).round().astype(np.uint8), ep.cameras["a"].rgb[1]
    )
    meta = json.loads((out / "meta" / "dexbev_alignment.json").read_text())
    assert meta["bev"]["frame"] == "roi_bottom_center"
    assert meta["episodes"][0]["T_world_bev"] == ep.meta["T_world_bev"]
    assert meta["calibration"]["a"]["format"] == "per-frame dataset fields"
    assert meta["provenance"]["icp"]["b"]["applied"] == 1
