import json

import numpy as np
from PIL import Image

from dexbev.config import load_config
from dexbev.tabletop_demo import run


def test_demo_writes_pictures_and_a_report(tmp_path):
    cfg = load_config("demo", [f"out_dir={tmp_path}", "width=320", "height=240"])
    report = run(cfg)
    for name in ["bev_rgb", "bev_height", "bev_vertex", "overview"] + [
        f"{c}_{k}" for c in cfg.cameras for k in ("rgb", "vertex")
    ]:
        assert (tmp_path / f"{name}.png").exists(), name
    assert Image.open(tmp_path / "bev_rgb.png").size == (224, 224)
    assert Image.open(tmp_path / "front_vertex.png").size == (320, 240)
    on_disk = json.loads((tmp_path / "report.json").read_text())
    assert on_disk["bev_occupied_cells"] == report["bev_occupied_cells"]
    assert set(on_disk["views"]) == {"front", "left", "right"}
    assert all(v["points_in_bev"] > 1000 for v in on_disk["views"].values())
    # The 1.2 x 0.9 m table covers 48% of the 1.5 m square; the floor lies below z_min.
    assert 0.4 < report["bev_occupancy"] < 0.56
    assert {"render RGB-D", "BEV image", "write PNGs"} <= set(report["seconds_per_stage"])
    # The table's colour fills the middle of the BEV image, and the red cube sits at (0.18, 0.12).
    bev = np.asarray(Image.open(tmp_path / "bev_rgb.png"))
    col, row = int((0.18 + 0.75) / 1.5 * 224), int((0.75 - 0.12) / 1.5 * 224)
    r, g, b = bev[row, col].astype(int)
    assert r > 120 and g < 80 and b < 80, bev[row, col]
    assert "BEV occupancy" in (tmp_path / "report.md").read_text()
