"""The Dagster code location loads, and its asset materialises in a real (ephemeral) instance."""

import dagster as dg

from assets.tabletop_demo import tabletop_demo_bev
from workflows.definitions import defs


def test_definitions_load_and_name_the_asset():
    repo = defs().get_repository_def()
    keys = {k.to_user_string() for k in repo.asset_graph.get_all_asset_keys()}
    assert "tabletop_demo_bev" in keys
    selected = dg.AssetSelection.from_string("key:tabletop_demo_bev+").resolve(repo.asset_graph)
    assert {k.to_user_string() for k in selected} == {"tabletop_demo_bev"}


def test_materialize_the_demo_asset(tmp_path):
    result = dg.materialize(
        [tabletop_demo_bev],
        instance=dg.DagsterInstance.ephemeral(),
        run_config={
            "ops": {
                "tabletop_demo_bev": {"config": {"out_dir": str(tmp_path), "overrides": ["width=320", "height=240"]}}
            }
        },
    )
    assert result.success
    metadata = result.asset_materializations_for_node("tabletop_demo_bev")[0].metadata
    assert metadata["bev_occupancy"].value > 0.4
    assert metadata["bev_preview"].value.startswith("![BEV image](data:image/png;base64,")
    assert (tmp_path / "overview.png").exists()
