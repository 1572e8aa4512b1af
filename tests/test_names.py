"""No name becomes a path unchecked: each bad name, in each place a name enters (a dataset, robot or experiment
config, a source's camera mapping, a store's manifest, a results partition), is a clear error naming the key and the
file, and nothing is written outside the store (the naming rule of `dexbev.names.check_name`)."""

import json
import shutil

import pytest
import yaml
from omegaconf import OmegaConf

from dexbev.config import conf_dir, load_experiment_config, replace_sections
from dexbev.data.checks import load_dataset_config
from dexbev.data.ingest import ingest
from dexbev.data.sources.lerobot import LeRobotSource
from dexbev.data.store import DatasetInfo, EpisodeStore, StoreError, StoreWriter
from dexbev.names import check_name
from dexbev.results import write_rows
from dexbev.robots import load_robot

#: `../x`, an absolute path, an empty name, a NUL byte and a 300-character name.
BAD = ["../x", "/abs", "", "a\0b", "n" * 300]
IDS = ["dotdot", "absolute", "empty", "nul", "long"]


def test_check_name_says_what_is_wrong():
    reasons = ["path separator", "path separator", "empty", "control character", "300 characters long"]
    for name, reason in zip(BAD, reasons):
        with pytest.raises(ValueError, match=f"conf/x.yaml: key: invalid camera name .*{reason}"):
            check_name(name, "camera", "conf/x.yaml: key")
    assert check_name("robot0_eye_in_hand", "camera") == "robot0_eye_in_hand"


@pytest.fixture(scope="module")
def conf(tmp_path_factory):
    conf = tmp_path_factory.mktemp("names") / "conf"
    shutil.copytree(conf_dir(), conf)
    return conf


def _dataset(conf, name: str, text: dict, base: str = "sim_lift_panda") -> str:
    """A dataset file over `base` with `text`'s keys replaced (its robot, BEV... composed as shipped)."""
    body = {"defaults": [f"/dataset/{base}", "_self_"], "name": name, **text}
    (conf / "dataset" / f"{name}.yaml").write_text("# @package _global_\n" + yaml.safe_dump(body))
    return name


LEROBOT = {"type": "lerobot", "root": "/nowhere", "fields": {"joint_positions": "observation.state"}}
MCAP = {"type": "mcap", "files": ["/nowhere/*.mcap"], "topics": {"joint_states": "/joint_states"}}


def _places(bad: str) -> dict[str, tuple[dict, str]]:
    """Where a name enters a dataset config -> (the config's keys, the key the error must name)."""
    cam = {"rgb": "observation.images.front"}
    return {
        "lerobot camera": ({"source": {**LEROBOT, "cameras": {bad: cam}}}, "source.cameras:"),
        "mcap camera": ({"source": {**MCAP, "cameras": {bad: {"image": "/front/color"}}}}, "source.cameras:"),
        "lerobot feature key": (
            {"source": {**LEROBOT, "cameras": {"front": {"rgb": bad}}}},
            "source.cameras.front.rgb",
        ),
        "camera settings": ({"cameras": {bad: {"depth_scale": 0.001}}}, "cameras:"),
        "bev camera": ({"bev": {"cameras": [bad]}}, r"bev.cameras\[0\]"),
        "sim task": ({"source": {"task": bad}}, "source.task"),
        "sim condition": ({"source": {"condition": bad}}, "source.condition"),
    }


PLACES = list(_places("x"))


@pytest.mark.parametrize("bad", BAD, ids=IDS)
@pytest.mark.parametrize("place", PLACES)
def test_a_bad_name_in_a_dataset_config_names_the_key_and_the_file(conf, place, bad, tmp_path):
    text, key = _places(bad)[place]
    name = _dataset(conf, f"bad_{PLACES.index(place)}_{IDS[BAD.index(bad)]}", text)
    with pytest.raises(ValueError, match=rf"dataset/{name}\.yaml: {key}.*(invalid|unknown benchmark condition)"):
        load_dataset_config(name, conf=conf)


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_a_bad_robot_name_names_the_robot_file(conf, bad, monkeypatch):
    text = (conf / "robot" / "panda.yaml").read_text().replace("name: panda", f"name: {json.dumps(bad)}")
    (conf / "robot" / "badbot.yaml").write_text(text)
    name = _dataset(conf, f"robot_{IDS[BAD.index(bad)]}", {"defaults": ["/dataset/sim_lift_panda", "_self_"]})
    (conf / "dataset" / f"{name}.yaml").write_text(
        (conf / "dataset" / f"{name}.yaml")
        .read_text()
        .replace("- /dataset/sim_lift_panda", "- /dataset/sim_lift_panda\n- override /robot@robot: badbot")
    )
    with pytest.raises(ValueError, match=rf"dataset/{name}\.yaml: robot.name: invalid robot name"):
        load_dataset_config(name, conf=conf)
    monkeypatch.setenv("DEXBEV_CONF_DIR", str(conf))
    with pytest.raises(ValueError, match=r"robot/badbot\.yaml: name: invalid robot name"):
        load_robot("badbot")
    with pytest.raises(ValueError, match="invalid robot name"):
        load_robot(bad)


def _experiment_places(bad: str) -> dict[str, tuple[str, str]]:
    """Where a name enters an experiment config -> (a YAML edit of demo.yaml, the key the error must name)."""
    q = json.dumps(bad)
    return {
        "eval task": (f"  task: {q}", "eval.task"),
        "eval robot": ("  robots:\n    " + f"{q}: sim_lift_panda", "eval.robots:"),
        "model camera": (f"model:\n  cameras: [{q}]", r"model.cameras\[0\]"),
    }


@pytest.mark.parametrize("bad", BAD, ids=IDS)
@pytest.mark.parametrize("place", list(_experiment_places("x")))
def test_a_bad_name_in_an_experiment_config_names_the_key_and_the_file(conf, place, bad):
    edit, key = _experiment_places(bad)[place]
    name = f"bad_{place.replace(' ', '_')}_{IDS[BAD.index(bad)]}"
    text = (conf / "experiment" / "demo.yaml").read_text().replace("name: demo", f"name: {name}")
    if place == "eval task":
        text = text.replace("  task: lift", edit)
    elif place == "eval robot":
        text = text.replace("  robots:", edit + "\n  robots_unused:")
    else:
        text += edit + "\n"
    (conf / "experiment" / f"{name}.yaml").write_text(text)
    with pytest.raises(ValueError, match=rf"experiment/{name}\.yaml: {key}.*invalid"):
        load_experiment_config(name, conf=conf)


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_a_bad_name_from_the_data_never_reaches_a_store(bad, tmp_path):
    """A camera name in a LeRobot source's mapping (the sim source derives it from the dataset's own features), a
    store manifest's camera and a results partition: each refused before anything is written."""
    root = tmp_path / "lerobot"
    (root / "meta").mkdir(parents=True)
    mapping = OmegaConf.create({**LEROBOT, "root": str(root), "cameras": {bad: {"rgb": "observation.images.front"}}})
    with pytest.raises(ValueError, match=r"lerobot/meta/info.json: source.cameras: invalid camera name"):
        LeRobotSource(mapping, load_robot("panda"))
    info = DatasetInfo("d", "raw", "panda", ["right"], 10.0, {bad: {"height": 8, "width": 8, "depth": False}}, {}, "h")
    store = tmp_path / "store"
    with pytest.raises(ValueError, match=r"store/raw .*: cameras: invalid camera name"):
        StoreWriter(store / "raw", info)
    manifest = store / "tampered" / "dataset.json"
    manifest.parent.mkdir(parents=True)
    manifest.write_text(json.dumps({**info.to_dict(), "cameras": {bad: {}}}))
    with pytest.raises(StoreError, match=r"tampered/dataset.json: cameras: invalid camera name"):
        EpisodeStore(manifest.parent)
    with pytest.raises(ValueError, match=r"results/sim_evaluation: invalid results partition name"):
        write_rows(store / "results", "sim_evaluation", bad, [])
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == [
        "lerobot",
        "lerobot/meta",
        "store",
        "store/tampered",
        "store/tampered/dataset.json",
    ]


def test_a_camera_named_to_leave_the_cache_never_reaches_it(sim_storage, sim_cfg, tmp_path):
    """The reported case: a LeRobot dataset whose config names a camera `../../etc`. Before, raw, aligned and cache
    took it and the cache wrote `cache/<dataset>/etc.*.npy` outside every shard; now ingestion refuses it."""
    from tests.data.test_bad_input import _copy_source, _lerobot_mapping

    root = _copy_source(sim_storage, tmp_path)
    source = dict(_lerobot_mapping(root))
    source["cameras"] = {"../../etc": source["cameras"]["agentview"]}
    cfg = replace_sections(sim_cfg, source=source)
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(ValueError, match=r"sim_lift_panda.yaml\)?: source.cameras: invalid camera"):
        ingest(cfg, tmp_path / "store" / "raw", tmp_path / "store" / "work", progress=False)
    assert sorted(tmp_path.rglob("*")) == before


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_a_bad_dataset_or_experiment_name_is_refused_before_any_file_is_read(conf, bad):
    with pytest.raises(ValueError, match="invalid dataset name"):
        load_dataset_config(bad, conf=conf)
    with pytest.raises(ValueError, match="invalid experiment name"):
        load_experiment_config(bad, conf=conf)
