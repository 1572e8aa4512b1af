"""The graph itself: asset keys, dependencies and automation (a snapshot a refactor must update on purpose),
the schedule, the trial-log sensor, and the data chain materialised for real in an ephemeral instance."""

import datetime
import json

import dagster as dg
import duckdb

from assets.resources import Hydra, Storage
from workflows.definitions import build_definitions

RESULT_MODELS = ("dexbev", "dexbev_bev", "ablation_2d", "state")
#: The result experiments, the fixed-camera test (trained on official demos), the baselines, the demo's and the
#: suite's; the single-change probes of docs/results/ are archived (conf/archive/experiment/), out of the graph.
RESULT_EXPERIMENTS = (
    *(f"result_{m}" for m in RESULT_MODELS),
    "official_dexbev",
    "official_dexbev_bev",
    "official_ablation_2d",
    "result_lerobot_act",
    "result_lerobot_diffusion",
    "result_lerobot_act_long",
    "result_lerobot_diffusion_long",
    "demo_dexbev",
    "renderer_dexbev",
    "layout_table_frame",
    "layout_world_frame",
    *(
        f"suite_{m}"
        for m in (
            "dexbev",
            "dexbev_bev",
            "ablation_2d",
            "lerobot_act",
            "lerobot_diffusion",
            "dexbev_head",
            "ablation_2d_head",
            "state",
        )
    ),
)
EXPECTED_DEPS = {
    "dataset_config": set(),
    "raw_episodes": {"dataset_config"},
    "aligned_episodes": {"raw_episodes"},
    "bev_cache": {"aligned_episodes"},
    "training_run/demo": {"bev_cache"},
    "sim_evaluation/demo": {"training_run/demo"},
    "training_run/ladder_state": {"bev_cache"},
    "sim_evaluation/ladder_state": {"training_run/ladder_state"},
    **{f"training_run/{e}": {"bev_cache"} for e in RESULT_EXPERIMENTS},
    **{f"sim_evaluation/{e}": {f"training_run/{e}"} for e in RESULT_EXPERIMENTS},
    "real_robot_results": set(),
    "results_db": {
        "aligned_episodes",
        "bev_cache",
        "real_robot_results",
        "training_run/demo",
        "sim_evaluation/demo",
        "training_run/ladder_state",
        "sim_evaluation/ladder_state",
        *(f"{stage}/{e}" for e in RESULT_EXPERIMENTS for stage in ("training_run", "sim_evaluation")),
    },
    "tabletop_demo_bev": set(),
    "reports": {"results_db"},
}


def _defs(tmp_path, **hydra):
    return build_definitions(resources={"storage": Storage(root=str(tmp_path)), "hydra": Hydra(**hydra)})


def test_asset_keys_deps_and_automation(tmp_path):
    defs = _defs(tmp_path)
    graph = defs.get_repository_def().asset_graph
    deps = {
        k.to_user_string(): {p.to_user_string() for p in graph.get(k).parent_keys} for k in graph.get_all_asset_keys()
    }
    assert deps == EXPECTED_DEPS
    for key in ("raw_episodes", "aligned_episodes", "bev_cache", "training_run/demo"):
        condition = graph.get(dg.AssetKey.from_user_string(key)).automation_condition
        assert condition.get_label() == "eager | (code_version_changed & ~missing)"
    assert graph.get(dg.AssetKey("results_db")).automation_condition.get_label() == "once_upstream_settles"
    # training_run/demo reads exactly the caches the experiment lists
    mapping = graph.get_partition_mapping(dg.AssetKey(["training_run", "demo"]), dg.AssetKey("bev_cache"))
    assert set(mapping.partition_keys) == {"sim_lift_panda", "sim_lift_ur5e"}
    sensors = {s.name: s for s in defs.sensors}
    assert sensors["automation"].default_status == dg.DefaultSensorStatus.RUNNING


def test_select_syntax_names_the_chain(tmp_path):
    graph = _defs(tmp_path).get_repository_def().asset_graph
    one_layer = dg.AssetSelection.from_string('key:"raw_episodes"+1').resolve(graph)
    assert {k.to_user_string() for k in one_layer} == {"raw_episodes", "aligned_episodes"}
    downstream = dg.AssetSelection.from_string("key:bev_cache+").resolve(graph)
    assert {k.to_user_string() for k in downstream} == {
        "bev_cache",
        "training_run/demo",
        "sim_evaluation/demo",
        "results_db",
        "reports",
        "training_run/ladder_state",
        "sim_evaluation/ladder_state",
        *(f"{s}/{e}" for e in RESULT_EXPERIMENTS for s in ("training_run", "sim_evaluation")),
    }


def test_nightly_schedule_reevaluates_each_trained_experiment(tmp_path):
    """One run request per condition of each eager experiment with a checkpoint, tagged with its experiment (the
    run queue's per-experiment limit); an experiment with no checkpoint yet is skipped."""
    defs = _defs(tmp_path)
    schedule = defs.get_schedule_def("nightly_evaluation")
    when = datetime.datetime(2026, 12, 15, 3, 0, tzinfo=datetime.UTC)
    instance = dg.DagsterInstance.ephemeral()
    assert isinstance(schedule(dg.build_schedule_context(instance, scheduled_execution_time=when)), dg.SkipReason)
    (tmp_path / "training" / "demo").mkdir(parents=True)
    (tmp_path / "training" / "demo" / "checkpoint.pt").write_bytes(b"")
    requests = list(schedule(dg.build_schedule_context(instance, scheduled_execution_time=when)))
    expected = ["official", "camera", "layout", "camera+layout", "mount", "camera+layout+mount"]
    assert sorted(r.partition_key for r in requests) == sorted(expected)
    assert all([k.to_user_string() for k in r.asset_selection] == ["sim_evaluation/demo"] for r in requests)
    assert all(r.tags["dexbev/experiment"] == "demo" for r in requests)
    assert len({r.run_key for r in requests}) == len(expected)


def test_trial_log_sensor_fires_on_new_and_edited_logs_only(tmp_path):
    defs = _defs(tmp_path)
    sensor = defs.get_sensor_def("real_robot_trials")
    row = {"task": "lift", "platform": "lab", "method": "dexbev", "checkpoint": "c", "trial": 1, "success": True}
    with dg.instance_for_test() as instance:
        (tmp_path / "trials").mkdir()
        log = tmp_path / "trials" / "day1.jsonl"
        log.write_text(json.dumps(row) + "\n")

        def tick(cursor):
            return sensor(dg.build_sensor_context(instance=instance, cursor=cursor, definitions=defs))

        first = tick(None)
        assert [r.asset_selection for r in first.run_requests] == [[dg.AssetKey("real_robot_results")]]
        assert isinstance(tick(first.cursor), dg.SkipReason)
        log.write_text(json.dumps(row) + "\n" + json.dumps({**row, "trial": 2}) + "\n")  # edited
        edited = tick(first.cursor)
        assert len(edited.run_requests) == 1 and edited.run_requests[0].run_key != first.run_requests[0].run_key
        (tmp_path / "trials" / "day2.csv").write_text("task,platform,method,checkpoint,trial,success\n")
        assert len(tick(edited.cursor).run_requests) == 1


def test_example_trial_log_runs_through_the_graph(tmp_path):
    """The published Tab. 3 example through `real_robot_results` and `results_db` in an ephemeral instance: the
    summary view holds the paper's counts, labelled published; a bad row in a second log is a failed (warn)
    check naming its line, and that log's good rows are kept."""
    import shutil

    from tests.results.test_trials import EXAMPLE, OURS

    defs = _defs(tmp_path)
    (tmp_path / "trials").mkdir()
    shutil.copy(EXAMPLE, tmp_path / "trials")
    (tmp_path / "trials" / "lab.jsonl").write_text(
        json.dumps({**OURS, "trial": 1, "success": True}) + "\n" + json.dumps({**OURS, "trial": "two"}) + "\n"
    )
    job = defs.resolve_implicit_global_asset_job_def()
    keys = [dg.AssetKey("real_robot_results"), dg.AssetKey("results_db"), dg.AssetKey("reports")]
    result = job.execute_in_process(instance=dg.DagsterInstance.ephemeral(), asset_selection=keys)
    assert result.success
    report = result.asset_materializations_for_node("reports")[0].metadata
    assert "28/30 (93.3%)" in report["tab3"].value and "published" in report["tab3"].value
    assert report["training_loss"].value.startswith("![training loss](data:image/png;base64,")
    assert (tmp_path / "reports" / "tab3_real_robot.md").read_text() == report["tab3"].value
    meta = result.asset_materializations_for_node("real_robot_results")[0].metadata
    assert (meta["trials_published"].value, meta["trials_ours"].value, meta["bad_rows"].value) == (450, 1, 1)
    assert "lab.jsonl:2" in meta["problems"].value and "Tab. 3" in meta["published_note"].value
    checks = [e for e in result.all_events if e.event_type_value == "ASSET_CHECK_EVALUATION"]
    (check,) = [e.asset_check_evaluation_data for e in checks]
    assert check.check_name == "trial_rows_valid" and not check.passed
    with duckdb.connect(defs.resources["results"].path, read_only=True) as con:
        rows = con.sql(
            "SELECT method, successes, trials, source FROM real_robot_summary "
            "WHERE task = 'fold_cloth' AND platform = 'agilex' ORDER BY method"
        ).fetchall()
        assert rows == [("dexbev", 28, 30, "published"), ("pi0", 20, 30, "published"), ("x_vla", 24, 30, "published")]
        assert con.sql("SELECT count(*) FROM real_robot WHERE source = 'ours'").fetchall()[0][0] == 1


def test_a_trial_logged_three_times_is_counted_once(tmp_path):
    """Trial 1 logged three times (twice in one log, once in another) beside trial 2: the summary counts 2 trials
    at 50%, and each repeat is a bad row naming its line and the first one, in `problems` and the check."""
    from tests.results.test_trials import OURS

    defs = _defs(tmp_path)
    (tmp_path / "trials").mkdir()
    one, two = json.dumps({**OURS, "trial": 1, "success": True}), json.dumps({**OURS, "trial": 2, "success": False})
    (tmp_path / "trials" / "a.jsonl").write_text(f"{one}\n{two}\n{one}\n")
    (tmp_path / "trials" / "b.jsonl").write_text(f"{one}\n")
    job = defs.resolve_implicit_global_asset_job_def()
    keys = [dg.AssetKey("real_robot_results"), dg.AssetKey("results_db")]
    result = job.execute_in_process(instance=dg.DagsterInstance.ephemeral(), asset_selection=keys)
    meta = result.asset_materializations_for_node("real_robot_results")[0].metadata
    assert (meta["trials_ours"].value, meta["bad_rows"].value) == (2, 2)
    first = f"{tmp_path / 'trials' / 'a.jsonl'}:1"
    for repeat in ("a.jsonl:3", "b.jsonl:1"):
        assert f"{repeat}: trial 1 of task 'lift'" in meta["problems"].value
    assert meta["problems"].value.count(f"repeats {first}") == 2
    (check,) = [
        e.asset_check_evaluation_data for e in result.all_events if e.event_type_value == "ASSET_CHECK_EVALUATION"
    ]
    assert check.check_name == "trial_rows_valid" and not check.passed and check.metadata["bad_rows"].value == 2
    with duckdb.connect(defs.resources["results"].path, read_only=True) as con:
        summary = con.sql("SELECT trials, successes, success_pct FROM real_robot_summary WHERE task = 'lift'")
        assert summary.fetchall() == [(2, 1, 50.0)]


def test_data_chain_checks_and_results_db_materialise(sim_storage, tmp_path):
    """The real assets on the session's sim stores (same config, so the stages find their work done)."""
    from tests.conftest import SIM_OVERRIDES

    storage, _ = sim_storage
    defs = build_definitions(
        resources={"storage": Storage(root=str(storage)), "hydra": Hydra(dataset_overrides=SIM_OVERRIDES)}
    )
    instance = dg.DagsterInstance.ephemeral()
    instance.add_dynamic_partitions("dataset", ["sim_lift_panda"])
    job = defs.resolve_implicit_global_asset_job_def()
    keys = [dg.AssetKey(k) for k in ("dataset_config", "raw_episodes", "aligned_episodes", "bev_cache")]
    result = job.execute_in_process(instance=instance, partition_key="sim_lift_panda", asset_selection=keys)
    assert result.success
    checks = {
        e.asset_check_evaluation_data.check_name: e.asset_check_evaluation_data.passed
        for e in result.all_events
        if e.event_type_value == "ASSET_CHECK_EVALUATION"
    }
    assert checks == {
        "calibration_sanity": True,
        "timelines_monotonic": True,
        "bev_view_invariance": True,
        "cache_rows_match_aligned_frames": True,
        "actions_finite": True,
        "bev_observed": True,
    }
    cache_meta = result.asset_materializations_for_node("bev_cache")[0].metadata
    assert 0.0 < cache_meta["observed_coverage"].value < 1.0 and cache_meta["robot_layer"].value is True
    meta = result.asset_materializations_for_node("aligned_episodes")[0].metadata
    assert meta["chunk_cv_after"].value < meta["chunk_cv_before"].value
    assert meta["alignment_preview"].value.startswith("![alignment preview](data:image/png;base64,")
    version = instance.get_latest_data_version_record(dg.AssetKey("dataset_config"), partition_key="sim_lift_panda")
    assert version is not None
    # (real_robot_results, results_db): the views answer SQL, the real-robot table exists empty.
    (storage / "trials").mkdir(exist_ok=True)
    out = job.execute_in_process(
        instance=instance, asset_selection=[dg.AssetKey("real_robot_results"), dg.AssetKey("results_db")]
    )
    assert out.success
    db = defs.resources["results"].path
    with duckdb.connect(db, read_only=True) as con:
        assert con.sql("SELECT count(*) FROM alignment").fetchall()[0][0] == 2
        assert con.sql("SELECT samples FROM datasets WHERE dataset = 'sim_lift_panda'").fetchall()[0][0] > 100
        assert con.sql("SELECT count(*) FROM real_robot").fetchall()[0][0] == 0


def test_the_archive_joins_the_graph_only_when_asked(tmp_path, monkeypatch):
    from dexbev.config import ARCHIVE, config_names

    archived = {f"{stage}/{e}" for e in config_names(ARCHIVE) for stage in ("training_run", "sim_evaluation")}
    live = {k.to_user_string() for k in _defs(tmp_path).get_repository_def().asset_graph.get_all_asset_keys()}
    assert len(archived) == 2 * 18 and not archived & live
    monkeypatch.setenv("DEXBEV_ARCHIVE", "1")
    every = {k.to_user_string() for k in _defs(tmp_path).get_repository_def().asset_graph.get_all_asset_keys()}
    assert every == live | archived
