"""Regression tests of the graph's automation, on a real (ephemeral) instance and a scratch copy of conf/.

Materialisations are reported as runless events, so the tests exercise exactly what the automation
sensor decides: which assets and partitions it requests, and that it requests nothing else.
"""

import shutil

import dagster as dg
import pytest
import yaml

from dexbev.config import conf_dir
from workflows.definitions import build_definitions
from workflows.resources import Hydra


def _experiment(conf, name, datasets):
    text = (conf / "experiment" / "demo.yaml").read_text().replace("name: demo", f"name: {name}")
    text = text.replace("datasets: [sim_lift_panda, sim_lift_ur5e]", f"datasets: [{', '.join(datasets)}]")
    (conf / "experiment" / f"{name}.yaml").write_text(text)


@pytest.fixture
def conf(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(conf_dir(), conf)
    _experiment(conf, "panda_only", ["sim_lift_panda"])
    _experiment(conf, "with_kinova", ["sim_lift_panda", "sim_lift_kinova"])
    return conf


def _defs(conf, tmp_path):
    from workflows.resources import Storage

    return build_definitions(resources={"hydra": Hydra(conf_dir=str(conf)), "storage": Storage(root=str(tmp_path / "store"))})


def _requested(result, defs) -> dict[str, set]:
    out = {}
    for key in defs.get_repository_def().asset_graph.get_all_asset_keys():
        if result.get_num_requested(key):
            out[key.to_user_string()] = set(result.get_requested_partitions(key))
    return out


def _materialise_all(instance, defs, datasets):
    graph = defs.get_repository_def().asset_graph
    for key in graph.get_all_asset_keys():
        node = graph.get(key)
        if node.partitions_def is None:
            parts = [None]
        elif isinstance(node.partitions_def, dg.DynamicPartitionsDefinition):
            parts = list(datasets)
        else:
            parts = node.partitions_def.get_partition_keys()
        for p in parts:
            instance.report_runless_asset_event(dg.AssetMaterialization(key, partition=p))


def _sync_partitions(instance, defs, cursor=None):
    sensor = defs.get_sensor_def("dataset_configs")
    ctx = dg.build_sensor_context(instance=instance, cursor=cursor, definitions=defs)
    result = sensor(ctx)
    for request in result.dynamic_partitions_requests:
        if isinstance(request, dg.AddDynamicPartitionsRequest):
            instance.add_dynamic_partitions(request.partitions_def_name, list(request.partition_keys))
        else:
            for key in request.partition_keys:
                instance.delete_dynamic_partition(request.partitions_def_name, key)
    return result


def _until_quiet(defs, instance, cursor, max_ticks=8) -> tuple[dict[str, set], int]:
    """Tick the automation, "running" what each tick requests (reported materialisations), until a tick
    requests nothing; returns everything requested, and asserts no partition was requested twice
    (except the results views, which refresh after each upstream stage lands)."""
    union: dict[str, set] = {}
    for tick in range(max_ticks):
        result = dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=cursor)
        cursor = result.cursor
        requested = _requested(result, defs)
        if not requested:
            return union, tick
        for key, parts in requested.items():
            assert key == "results_db" or not (union.get(key, set()) & parts), f"{key} {parts} requested twice"
            union.setdefault(key, set()).update(parts)
            for p in parts:
                instance.report_runless_asset_event(dg.AssetMaterialization(dg.AssetKey.from_user_string(key), partition=p))
    raise AssertionError(f"automation still requesting after {max_ticks} ticks: {requested}")


@pytest.fixture
def settled(conf, tmp_path):
    """Two datasets, everything materialised, and a baseline tick that requests nothing."""
    defs = _defs(conf, tmp_path)
    instance = dg.DagsterInstance.ephemeral()
    sync = _sync_partitions(instance, defs)
    assert set(instance.get_dynamic_partitions("dataset")) == {"sim_lift_panda", "sim_lift_ur5e"}
    _materialise_all(instance, defs, ["sim_lift_panda", "sim_lift_ur5e"])
    first = dg.evaluate_automation_conditions(defs=defs, instance=instance)
    quiet = dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=first.cursor)
    assert _requested(quiet, defs) == {}
    return defs, instance, quiet.cursor, sync.cursor


def test_nothing_is_requested_when_nothing_changed(settled):
    defs, instance, cursor, _ = settled
    again = dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=cursor)
    assert _requested(again, defs) == {}


def test_adding_a_dataset_requests_its_chain_and_the_experiments_that_list_it(settled, conf, tmp_path):
    defs, instance, cursor, sensor_cursor = settled
    text = (conf / "dataset" / "sim_lift_panda.yaml").read_text()
    (conf / "dataset" / "sim_lift_kinova.yaml").write_text(
        text.replace("robot@robot: panda", "robot@robot: kinova3").replace("name: sim_lift_panda", "name: sim_lift_kinova"))
    sync = _sync_partitions(instance, defs, sensor_cursor)
    assert not sync.run_requests  # a new dataset is picked up by automation (its partition is missing), not re-run
    assert "sim_lift_kinova" in instance.get_dynamic_partitions("dataset")
    requested, ticks = _until_quiet(defs, instance, cursor)
    conditions = {"official", "camera", "layout", "camera+layout"}
    assert requested == {
        "dataset_config": {"sim_lift_kinova"}, "raw_episodes": {"sim_lift_kinova"},
        "aligned_episodes": {"sim_lift_kinova"}, "bev_cache": {"sim_lift_kinova"},
        "training_run/with_kinova": {None}, "sim_evaluation/with_kinova": conditions, "results_db": {None},
    }


def test_editing_a_robot_reruns_only_the_datasets_of_that_robot(settled, conf):
    defs, instance, cursor, sensor_cursor = settled
    robot = conf / "robot" / "ur5e.yaml"
    cfg = yaml.safe_load(robot.read_text())
    cfg["arms"]["right"]["tcp"]["offset"] = [0.0, 0.0, 0.005]  # a re-measured TCP
    robot.write_text(yaml.safe_dump(cfg))
    sync = _sync_partitions(instance, defs, sensor_cursor)
    assert [(r.partition_key, [k.to_user_string() for k in r.asset_selection]) for r in sync.run_requests] == [
        ("sim_lift_ur5e", ["dataset_config"])]
    # The sensor's run re-materialises that config; automation then takes its chain and its experiments.
    instance.report_runless_asset_event(dg.AssetMaterialization(dg.AssetKey("dataset_config"), partition="sim_lift_ur5e"))
    requested, ticks = _until_quiet(defs, instance, cursor)
    conditions = {"official", "camera", "layout", "camera+layout"}
    assert requested == {
        "raw_episodes": {"sim_lift_ur5e"}, "aligned_episodes": {"sim_lift_ur5e"}, "bev_cache": {"sim_lift_ur5e"},
        "training_run/demo": {None}, "sim_evaluation/demo": conditions, "results_db": {None},
    }


def test_removing_a_dataset_file_removes_its_partition(settled, conf):
    defs, instance, _, sensor_cursor = settled
    (conf / "dataset" / "sim_lift_ur5e.yaml").unlink()
    _sync_partitions(instance, defs, sensor_cursor)
    assert set(instance.get_dynamic_partitions("dataset")) == {"sim_lift_panda"}
