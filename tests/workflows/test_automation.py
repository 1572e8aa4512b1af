"""Regression tests of the graph's automation, on a real (ephemeral) instance and a scratch copy of conf/.

Materialisations are reported as runless events, so the tests exercise exactly what the automation
sensor decides: which assets and partitions it requests, and that it requests nothing else.
"""

import shutil

import dagster as dg
import pytest
import yaml
from dagster._core.definitions.data_version import DATA_VERSION_TAG

from assets.resources import Hydra
from dexbev.config import conf_dir
from dexbev.protocol import CONDITIONS
from workflows.definitions import build_definitions


def _experiment(conf, name, datasets):
    text = (conf / "experiment" / "demo.yaml").read_text().replace("name: demo", f"name: {name}")
    text = text.replace("datasets: [sim_lift_panda, sim_lift_ur5e]", f"datasets: [{', '.join(datasets)}]")
    (conf / "experiment" / f"{name}.yaml").write_text(text)


@pytest.fixture
def conf(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(conf_dir(), conf)
    # A fixed graph: the two demo datasets and the demo experiment, whatever else conf/ ships.
    for path in (conf / "dataset").glob("*.yaml"):
        if path.stem not in ("sim_lift_panda", "sim_lift_ur5e"):
            path.unlink()
    for path in (conf / "experiment").glob("*.yaml"):
        if path.stem != "demo":
            path.unlink()
    _experiment(conf, "panda_only", ["sim_lift_panda"])
    return conf


def _defs(conf, tmp_path):
    from assets.resources import Storage

    return build_definitions(
        resources={"hydra": Hydra(conf_dir=str(conf)), "storage": Storage(root=str(tmp_path / "store"))}
    )


def _requested(result, defs) -> dict[str, set]:
    out = {}
    for key in defs.get_repository_def().asset_graph.get_all_asset_keys():
        if result.get_num_requested(key):
            out[key.to_user_string()] = set(result.get_requested_partitions(key))
    return out


def _report(instance, key: str | dg.AssetKey, partition=None, version: str | None = None):
    """A runless materialisation, as a stage run reports it, with its data version (a fresh one by default:
    the stage produced new data)."""
    key = dg.AssetKey.from_user_string(key) if isinstance(key, str) else key
    _report.count += 1
    version = version or f"v{_report.count}"
    instance.report_runless_asset_event(
        dg.AssetMaterialization(key, partition=partition, tags={DATA_VERSION_TAG: version})
    )


_report.count = 0


def _materialise_all(instance, defs, datasets, skip=lambda key: False):
    graph = defs.get_repository_def().asset_graph
    for key in graph.get_all_asset_keys():
        if skip(key):
            continue
        node = graph.get(key)
        if node.partitions_def is None:
            parts = [None]
        elif isinstance(node.partitions_def, dg.DynamicPartitionsDefinition):
            parts = list(datasets)
        else:
            parts = node.partitions_def.get_partition_keys()
        for p in parts:
            _report(instance, key, p)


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
    (the results views too: they refresh once, after the last upstream stage lands)."""
    union: dict[str, set] = {}
    for tick in range(max_ticks):
        result = dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=cursor)
        cursor = result.cursor
        requested = _requested(result, defs)
        if not requested:
            return union, tick
        for key, parts in requested.items():
            assert not (union.get(key, set()) & parts), f"{key} {parts} requested twice"
            union.setdefault(key, set()).update(parts)
            for p in parts:
                _report(instance, key, p)
    raise AssertionError(f"automation still requesting after {max_ticks} ticks: {requested}")


def _settle(defs, instance) -> tuple[str, str]:
    """The two demo datasets registered, everything materialised, and a baseline tick that requests nothing;
    returns the automation's and the dataset sensor's cursors."""
    sync = _sync_partitions(instance, defs)
    assert set(instance.get_dynamic_partitions("dataset")) == {"sim_lift_panda", "sim_lift_ur5e"}
    _materialise_all(instance, defs, ["sim_lift_panda", "sim_lift_ur5e"])
    first = dg.evaluate_automation_conditions(defs=defs, instance=instance)
    quiet = dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=first.cursor)
    assert _requested(quiet, defs) == {}
    return quiet.cursor, sync.cursor


@pytest.fixture
def settled(conf, tmp_path):
    defs = _defs(conf, tmp_path)
    instance = dg.DagsterInstance.ephemeral()
    return defs, instance, *_settle(defs, instance)


def test_nothing_is_requested_when_nothing_changed(settled):
    defs, instance, cursor, _ = settled
    again = dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=cursor)
    assert _requested(again, defs) == {}


def test_adding_a_dataset_requests_its_chain_and_the_experiments_that_list_it(settled, conf, tmp_path):
    _, instance, cursor, sensor_cursor = settled
    text = (conf / "dataset" / "sim_lift_panda.yaml").read_text()
    (conf / "dataset" / "sim_lift_kinova.yaml").write_text(
        text.replace("robot@robot: panda", "robot@robot: kinova3").replace(
            "name: sim_lift_panda", "name: sim_lift_kinova"
        )
    )
    _experiment(conf, "with_kinova", ["sim_lift_panda", "sim_lift_kinova"])
    defs = _defs(conf, tmp_path)  # the code location reloads and finds the new experiment
    sync = _sync_partitions(instance, defs, sensor_cursor)
    assert not sync.run_requests  # a new dataset is picked up by automation (its partition is missing), not re-run
    assert "sim_lift_kinova" in instance.get_dynamic_partitions("dataset")
    requested, ticks = _until_quiet(defs, instance, cursor)
    conditions = set(CONDITIONS)
    assert requested == {
        "dataset_config": {"sim_lift_kinova"},
        "raw_episodes": {"sim_lift_kinova"},
        "aligned_episodes": {"sim_lift_kinova"},
        "bev_cache": {"sim_lift_kinova"},
        "training_run/with_kinova": {None},
        "sim_evaluation/with_kinova": conditions,
        "results_db": {None},
        "reports": {None},
    }


def test_editing_a_robot_reruns_only_the_datasets_of_that_robot(settled, conf):
    defs, instance, cursor, sensor_cursor = settled
    robot = conf / "robot" / "ur5e.yaml"
    cfg = yaml.safe_load(robot.read_text())
    cfg["arms"]["right"]["tcp"]["offset"] = [0.0, 0.0, 0.005]  # a re-measured TCP
    robot.write_text(yaml.safe_dump(cfg))
    _assert_exactly_the_chain_reruns(defs, instance, cursor, sensor_cursor, "sim_lift_ur5e", "demo")


def _assert_exactly_the_chain_reruns(defs, instance, cursor, sensor_cursor, dataset, experiment) -> str:
    """The sensor requests only `dataset_config[dataset]`; once that lands, automation requests exactly the
    dataset's chain, the experiment that lists it and the results views. Returns the sensor's new cursor."""
    sync = _sync_partitions(instance, defs, sensor_cursor)
    assert [(r.partition_key, [k.to_user_string() for k in r.asset_selection]) for r in sync.run_requests] == [
        (dataset, ["dataset_config"])
    ]
    # The sensor's run re-materialises that config; automation then takes its chain and its experiments.
    _report(instance, "dataset_config", dataset)
    requested, _ = _until_quiet(defs, instance, cursor)
    conditions = set(CONDITIONS)
    assert requested == {
        "raw_episodes": {dataset},
        "aligned_episodes": {dataset},
        "bev_cache": {dataset},
        f"training_run/{experiment}": {None},
        f"sim_evaluation/{experiment}": conditions,
        "results_db": {None},
        "reports": {None},
    }
    return sync.cursor


def test_a_config_edit_that_changes_no_stage_hash_triggers_nothing(settled, conf):
    defs, instance, cursor, sensor_cursor = settled
    path = conf / "dataset" / "sim_lift_panda.yaml"
    text = path.read_text()
    assert text.endswith("\n") and "\ncache:" not in text and "\nbev:" not in text  # both come from the template
    path.write_text("# a comment\n" + text + "cache:\n  workers: 1\n")
    sync = _sync_partitions(instance, defs, sensor_cursor)
    assert not sync.run_requests  # the number of workers changes how the cache is built, not what it holds
    assert _requested(dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=cursor), defs) == {}
    # the BEV raster's hole filling is read by the cache alone: the chain from the cache down reruns
    path.write_text(text + "bev:\n  fill: 1\n")
    sync = _sync_partitions(instance, defs, sync.cursor)
    assert [r.partition_key for r in sync.run_requests] == ["sim_lift_panda"]


def test_removing_a_dataset_file_removes_its_partition(settled, conf):
    defs, instance, _, sensor_cursor = settled
    (conf / "dataset" / "sim_lift_ur5e.yaml").unlink()
    _sync_partitions(instance, defs, sensor_cursor)
    assert set(instance.get_dynamic_partitions("dataset")) == {"sim_lift_panda"}


def _lerobot_episode(ds, n):
    import numpy as np

    for t in range(n):
        ds.add_frame({"observation.state": np.full(7, 0.1 * t, np.float32), "task": "pick"})
    ds.save_episode()
    ds.finalize()


def test_appending_an_episode_to_a_lerobot_source_reruns_exactly_its_chain(conf, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "lab_pick"
    features = {"observation.state": {"dtype": "float32", "shape": (7,), "names": None}}
    _lerobot_episode(LeRobotDataset.create("lab/pick", fps=10, features=features, root=root, use_videos=False), 3)
    groups = "".join(f"  - /{g}@{g}: default\n" for g in ("bev", "temporal", "alignment", "cache"))
    (conf / "dataset" / "lab_pick.yaml").write_text(
        f"# @package _global_\ndefaults:\n  - /robot@robot: panda\n{groups}  - _self_\n"
        + f"\nname: lab_pick\nsource: {{type: lerobot, root: '{root}', "
        + "fields: {joint_positions: observation.state}}\n"
    )
    _experiment(conf, "lab_only", ["lab_pick"])
    datasets = ["sim_lift_panda", "sim_lift_ur5e", "lab_pick"]
    defs = _defs(conf, tmp_path)
    instance = dg.DagsterInstance.ephemeral()
    sync = _sync_partitions(instance, defs)
    assert set(instance.get_dynamic_partitions("dataset")) == set(datasets)
    _materialise_all(instance, defs, datasets)
    first = dg.evaluate_automation_conditions(defs=defs, instance=instance)
    cursor = dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=first.cursor).cursor
    assert not _sync_partitions(instance, defs, sync.cursor).run_requests  # nothing changed yet

    _lerobot_episode(LeRobotDataset("lab/pick", root=root), 4)  # lerobot appends a second episode
    sensor_cursor = _assert_exactly_the_chain_reruns(defs, instance, cursor, sync.cursor, "lab_pick", "lab_only")
    assert not _sync_partitions(instance, defs, sensor_cursor).run_requests  # and then it is quiet again


def test_an_experiment_listing_an_unknown_dataset_does_not_load(conf, tmp_path):
    _experiment(conf, "typo", ["sim_lift_pandaa"])
    with pytest.raises(ValueError, match=r"typo.yaml: lists dataset 'sim_lift_pandaa', which has no config"):
        _defs(conf, tmp_path)


def test_the_raw_hash_follows_the_source_files(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dexbev.config import replace_sections
    from dexbev.data.checks import load_dataset_config
    from dexbev.data.stages import raw_hash

    root = tmp_path / "ds"
    features = {"observation.state": {"dtype": "float32", "shape": (7,), "names": None}}
    _lerobot_episode(LeRobotDataset.create("lab/pick", fps=10, features=features, root=root, use_videos=False), 3)
    cfg = replace_sections(load_dataset_config("sim_lift_panda"), source={"type": "lerobot", "root": str(root)})
    before = raw_hash(cfg)
    assert raw_hash(cfg) == before
    _lerobot_episode(LeRobotDataset("lab/pick", root=root), 2)
    assert raw_hash(cfg) != before


def test_a_new_trial_log_refreshes_only_the_results_views(settled):
    """The trial sensor's run lands `real_robot_results`; automation then refreshes `results_db` and `reports`
    once each, and retrains or re-evaluates nothing."""
    defs, instance, cursor, _ = settled
    _report(instance, "real_robot_results")
    requested, _ = _until_quiet(defs, instance, cursor)
    assert requested == {"results_db": {None}, "reports": {None}}


def test_on_demand_datasets_are_tracked_only_once_opted_in(conf, tmp_path, monkeypatch):
    """A fresh instance gets no partition for an `automation: on_demand` dataset, so nothing builds it; once
    `python -m workflows.track` adds one, automation builds its chain and the sensor re-runs it on an edit."""
    from workflows.track import main as track

    text = (conf / "dataset" / "sim_lift_panda.yaml").read_text()
    (conf / "dataset" / "sim_lift_heavy.yaml").write_text(
        text.replace("name: sim_lift_panda", "name: sim_lift_heavy\nautomation: on_demand")
    )
    monkeypatch.setenv("DEXBEV_CONF_DIR", str(conf))
    monkeypatch.setenv("DAGSTER_HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    defs = _defs(conf, tmp_path)
    instance = dg.DagsterInstance.get()
    quiet_cursor, sensor_cursor = _settle(defs, instance)  # the on-demand dataset has no partition

    with pytest.raises(SystemExit):
        track(["sim_lift_nowhere"])
    assert track(["sim_lift_heavy"]) == 0
    assert "sim_lift_heavy" in instance.get_dynamic_partitions("dataset")
    again = _sync_partitions(instance, defs, sensor_cursor)
    assert not again.run_requests  # opted in, unchanged: automation builds it (its partition is missing)
    requested, _ = _until_quiet(defs, instance, quiet_cursor)
    assert {k: v for k, v in requested.items() if k in ("dataset_config", "bev_cache")} == {
        "dataset_config": {"sim_lift_heavy"},
        "bev_cache": {"sim_lift_heavy"},
    }
    heavy = conf / "dataset" / "sim_lift_heavy.yaml"
    heavy.write_text(heavy.read_text().replace("robot@robot: panda", "robot@robot: ur5e"))
    edited = _sync_partitions(instance, defs, again.cursor)
    assert [(r.partition_key, [k.to_user_string() for k in r.asset_selection]) for r in edited.run_requests] == [
        ("sim_lift_heavy", ["dataset_config"])
    ]
    assert track(["sim_lift_heavy", "--stop"]) == 0
    assert "sim_lift_heavy" not in instance.get_dynamic_partitions("dataset")


def test_a_new_checkpoint_of_an_on_demand_experiment_triggers_its_evaluations(conf, tmp_path):
    """An on-demand experiment is never trained unasked; once someone materialises its training, automation
    evaluates the new checkpoint under every condition, and refreshes the results once."""
    text = (conf / "experiment" / "demo.yaml").read_text().replace("automation: eager", "automation: on_demand")
    (conf / "experiment" / "asked.yaml").write_text(text.replace("name: demo", "name: asked"))
    defs = _defs(conf, tmp_path)
    instance = dg.DagsterInstance.ephemeral()
    _sync_partitions(instance, defs)
    # everything but the on-demand experiment's assets
    _materialise_all(instance, defs, ["sim_lift_panda", "sim_lift_ur5e"], skip=lambda key: key.path[-1] == "asked")
    first = dg.evaluate_automation_conditions(defs=defs, instance=instance)
    assert "training_run/asked" not in _requested(first, defs)
    requested, _ = _until_quiet(defs, instance, first.cursor)
    assert "training_run/asked" not in requested and "sim_evaluation/asked" not in requested
    _report(instance, "training_run/asked")  # trained by hand: a new checkpoint
    requested, _ = _until_quiet(defs, instance, first.cursor)
    assert requested == {"sim_evaluation/asked": set(CONDITIONS), "results_db": {None}, "reports": {None}}


def _trial_sensor_tick(defs, instance, cursor=None):
    sensor = defs.get_sensor_def("real_robot_trials")
    return sensor(dg.build_sensor_context(instance=instance, cursor=cursor, definitions=defs))


def test_a_ui_started_after_make_demo_starts_nothing(tmp_path):
    """`make demo`'s materialisations (workflows.demo.demo_plan, on the shipped conf/) on an instance, then what a
    fresh `make ui` daemon does on its first ticks with empty cursors: the dataset sensor, the trial-log sensor and
    the automation sensor. None may start a run, and the dataset sensor registers no partition automation would build
    (before: `sim_lift_panda_head`'s chain, and `real_robot_results` again)."""
    import json

    from workflows.demo import EXAMPLE_TRIALS, demo_plan

    defs = _defs(conf_dir(), tmp_path)
    hydra = defs.resources["hydra"]
    exp = hydra.experiment("demo")
    instance = dg.DagsterInstance.ephemeral()
    instance.add_dynamic_partitions("dataset", list(exp.datasets))
    trials = tmp_path / "store" / "trials"
    trials.mkdir(parents=True)
    shutil.copyfile(EXAMPLE_TRIALS, trials / EXAMPLE_TRIALS.name)
    job = defs.resolve_implicit_global_asset_job_def()
    for keys, partition in demo_plan(exp):
        if keys == ["real_robot_results", "results_db", "reports"]:  # cheap: run for real, metadata and all
            keys = ["real_robot_results"]
            job.execute_in_process(instance=instance, asset_selection=[dg.AssetKey(keys[0])], raise_on_error=True)
            keys = ["results_db", "reports"]
        for key in keys:
            _report(instance, key, partition)

    sync = _sync_partitions(instance, defs)
    assert sync.run_requests == []
    assert set(instance.get_dynamic_partitions("dataset")) == set(exp.datasets), json.loads(sync.cursor)
    trial_tick = _trial_sensor_tick(defs, instance)
    assert trial_tick.run_requests == [] and trial_tick.cursor, trial_tick  # the demo read these logs
    first = dg.evaluate_automation_conditions(defs=defs, instance=instance)
    assert _requested(first, defs) == {}
    # A new trial log is still picked up.
    (trials / "lab.jsonl").write_text(
        json.dumps({"task": "lift", "platform": "lab", "method": "dexbev", "checkpoint": "c", "trial": 1, "success": 1})
    )
    assert [r.asset_selection for r in _trial_sensor_tick(defs, instance, trial_tick.cursor).run_requests] == [
        [dg.AssetKey("real_robot_results")]
    ]
