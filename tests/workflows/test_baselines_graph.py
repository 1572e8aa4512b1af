"""LeRobot's ACT and Diffusion Policy through the graph: `training_run/<experiment>` trains and saves them (our
checkpoint and LeRobot's own format), `sim_evaluation/<experiment>` loads and evaluates them, and `results_db`
answers SQL over their rows."""

import dagster as dg
import duckdb
import pytest

from assets.resources import Hydra, Storage
from workflows.definitions import build_definitions

TINY = [
    "datasets=[sim_lift_panda]",
    "train.steps=2",
    "eval.episodes=1",
    "eval.workers=1",
    "~eval.robots",
    "+eval.robots={panda: sim_lift_panda}",
]


@pytest.mark.parametrize("model", ["act", "diffusion"])
def test_a_baseline_trains_saves_loads_and_evaluates_through_the_graph(sim_storage, model):
    from lerobot.policies.factory import get_policy_class

    from tests.conftest import SIM_OVERRIDES

    storage, _ = sim_storage
    name = f"result_lerobot_{model}"
    defs = build_definitions(
        resources={
            "storage": Storage(root=str(storage)),
            "hydra": Hydra(dataset_overrides=SIM_OVERRIDES, experiment_overrides=TINY),
        }
    )
    instance = dg.DagsterInstance.ephemeral()
    job = defs.resolve_implicit_global_asset_job_def()
    trained = job.execute_in_process(instance=instance, asset_selection=[dg.AssetKey(["training_run", name])])
    assert trained.success
    meta = trained.asset_materializations_for_node(f"training_run__{name}")[0].metadata
    assert meta["steps"].value == 2 and meta["final_loss"].value > 0
    out = storage / "training" / name
    policy = get_policy_class(model).from_pretrained(out / "pretrained_model")  # LeRobot's own loader
    assert policy.config.pretrained_backbone_weights is None and policy.config.input_features
    evaluated = job.execute_in_process(
        instance=instance, partition_key="official", asset_selection=[dg.AssetKey(["sim_evaluation", name])]
    )
    assert evaluated.success
    assert evaluated.asset_materializations_for_node(f"sim_evaluation__{name}")[0].metadata["episodes"].value == 1
    kept = list((storage / "results" / "sim_evaluation").glob(".*.episodes"))
    assert not kept, kept  # each episode was kept until the rows were written, then the folder went
    (storage / "trials").mkdir(exist_ok=True)
    assert job.execute_in_process(instance=instance, asset_selection=[dg.AssetKey("results_db")]).success
    with duckdb.connect(defs.resources["results"].path, read_only=True) as con:
        rows = con.execute(
            "SELECT robot, steps, checkpoint_steps FROM sim_evaluation WHERE experiment = ?", [name]
        ).fetchall()
    assert rows == [("panda", rows[0][1], 2)] and 0 < rows[0][1] <= 200
