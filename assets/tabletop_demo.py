"""The table-top demo as an asset: render 3 cameras, lift them to 3D, rasterise one BEV image."""

import base64
from pathlib import Path

import dagster as dg

from dexbev import tabletop_demo
from dexbev.config import load_config


class TabletopDemoConfig(dg.Config):
    out_dir: str = "outputs/dagster/tabletop_demo"
    overrides: list[str] = []  # Hydra overrides of conf/demo.yaml, e.g. ["width=320", "height=240"]


@dg.asset(group_name="demo", code_version="1", kinds={"python", "mujoco"})
def tabletop_demo_bev(config: TabletopDemoConfig) -> dg.MaterializeResult:
    """BEV image, height map and aligned vertex maps of the MuJoCo table-top demo scene."""
    report = tabletop_demo.run(load_config("demo", [f"out_dir={config.out_dir}", *config.overrides]))
    out = Path(config.out_dir)
    preview = base64.b64encode((out / "bev_rgb.png").read_bytes()).decode()
    return dg.MaterializeResult(
        metadata={
            "bev_preview": dg.MetadataValue.md(f"![BEV image](data:image/png;base64,{preview})"),
            "bev_occupancy": dg.MetadataValue.float(report["bev_occupancy"]),
            "points_per_view": dg.MetadataValue.json(report["views"]),
            "seconds_per_stage": dg.MetadataValue.json(report["seconds_per_stage"]),
            "overview": dg.MetadataValue.path(str(out / "overview.png")),
        }
    )
