"""Bad configs and calibration files: each is an error that names the file and the rule, early."""

import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml

from dexbev.config import conf_dir, replace_sections
from dexbev.data.calibration import load_calibration
from dexbev.data.checks import ConfigError, check_dataset_config, load_dataset_config
from dexbev.data.ingest import ingest
from dexbev.names import check_storage_root
from tests.data.test_bad_input import _copy_source, _lerobot_mapping

K = [[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]]


@pytest.mark.parametrize(
    "override, match",
    [
        ("cache.chunk_steps=0", r"cache.chunk_steps must be >= 1, got 0"),
        ("cache.chunk_spacing_s=0", r"cache.chunk_spacing_s must be > 0"),
        ("cache.view_size=[0,128]", r"cache.view_size\[0\] must be >= 1, got 0"),
        ("cache.view_size=[128]", r"cache.view_size must be a list of 2 numbers"),
        ("+cameras.agentview.depth_scale=0", r"cameras.agentview.depth_scale must be > 0, got 0"),
        ("+cameras.agentview.depth_scale=abc", r"cameras.agentview.depth_scale must be a number, got 'abc'"),
        (
            "+cameras.agentview.extrinsic_override.rotation_deg=[1,2]",
            r"cameras.agentview.extrinsic_override.rotation_deg must be a list of 3 numbers, got \[1, 2\]",
        ),
        (
            "+cameras.agentview.extrinsic_override.translation=[0,0,x]",
            r"cameras.agentview.extrinsic_override.translation\[2\] must be a number, got 'x'",
        ),
        ("+cameras.agentview.depth_scal=0.001", r"cameras.agentview has unknown keys \['depth_scal'\]"),
        ("bev.extent=-1", r"bev.extent must be > 0"),
        ("bev.z_min=2.0", r"bev.z_min \(2.0\) must be below bev.z_max"),
        ("temporal.v_std=0", r"temporal.v_std must be > 0"),
        ("temporal.static=bogus", r"temporal.static must be keep or drop, got 'bogus'"),
        ("alignment.depth.plausible_m=[20,0.01]", r"alignment.depth.plausible_m must be \[low, high\] with low < high"),
    ],
)
def test_bad_values_name_the_config_file_and_key(override, match):
    with pytest.raises(ConfigError, match=r"conf/dataset/sim_lift_panda.yaml: " + match):
        load_dataset_config("sim_lift_panda", [override])


def test_stages_check_configs_built_in_code_too(sim_cfg, tmp_path):
    bad = replace_sections(sim_cfg, cache={**dict(sim_cfg.cache), "chunk_steps": 0})
    with pytest.raises(ConfigError, match="cache.chunk_steps must be >= 1"):
        check_dataset_config(bad)
    with pytest.raises(ConfigError, match="cache.chunk_steps must be >= 1"):
        ingest(bad, tmp_path / "raw", tmp_path / "work", progress=False)


@pytest.fixture
def scratch_conf(tmp_path, monkeypatch):
    conf = tmp_path / "conf"
    shutil.copytree(conf_dir(), conf)
    monkeypatch.setenv("DEXBEV_CONF_DIR", str(conf))
    return conf


def test_yaml_syntax_error_in_a_dataset_config_names_the_file(scratch_conf):
    path = scratch_conf / "dataset" / "sim_lift_panda.yaml"
    path.write_text(path.read_text() + "\nbev: {frame: robot_base\n  roi: [1, 2\n")
    with pytest.raises(ValueError, match=r"sim_lift_panda.yaml: invalid YAML: .*line \d+"):
        load_dataset_config("sim_lift_panda")


def test_a_robot_without_a_model_section_is_named_when_its_dataset_config_loads(scratch_conf):
    """Before, an experiment on such a robot loaded and the pipeline failed later with "ConfigAttributeError: Missing
    key model ... (an internal error)"; now composing any dataset on it names the robot's file."""
    from dexbev.config import load_experiment_config

    path = scratch_conf / "robot" / "panda.yaml"
    cfg = yaml.safe_load(path.read_text())
    del cfg["model"]
    path.write_text(yaml.safe_dump(cfg))
    load_experiment_config("demo")  # lists sim_lift_panda; its own file is fine
    with pytest.raises(
        ValueError,
        match=r"conf/robot/panda.yaml \(the robot of .*sim_lift_panda.yaml\): the robot "
        r"config needs a `model` section, \{source: robosuite",
    ):
        load_dataset_config("sim_lift_panda")
    from dexbev.robots import load_robot

    with pytest.raises(ValueError, match=r"conf/robot/panda.yaml: the robot config needs a `model` section.*got None"):
        load_robot("panda")


def test_yaml_syntax_error_in_a_robot_config_names_that_file(scratch_conf):
    path = scratch_conf / "robot" / "panda.yaml"
    path.write_text(path.read_text().replace("base: {body: robot0_base}", "base: {body: robot0_base"))
    with pytest.raises(ValueError, match=r"invalid YAML: .*robot/panda.yaml"):
        load_dataset_config("sim_lift_panda")


def test_a_robot_config_with_an_unknown_joint_blames_the_robot_config(sim_storage, sim_cfg, tmp_path):
    robot = yaml.safe_load((conf_dir() / "robot" / "panda.yaml").read_text())
    robot["arms"]["right"]["joints"][0] = "robot0_joint_1"
    cfg = replace_sections(sim_cfg, robot=robot, source=dict(_lerobot_mapping(_copy_source(sim_storage, tmp_path))))
    with pytest.raises(
        ValueError, match=r"robot 'panda' \(conf/robot/panda.yaml\): names not in its model: \['robot0_joint_1'\]"
    ):
        ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)


# ---------------------------------------------------------------------------------------------
# Calibration files


def test_yaml_syntax_error_in_a_calibration(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text("K: [[500, 0, 319.5], [0, 500, 239.5]\nwidth: 640\n")
    with pytest.raises(ValueError, match=r"cam.yaml: bad calibration: invalid YAML"):
        load_calibration(path)


def test_a_binary_calibration_file(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe" * 8)
    with pytest.raises(ValueError, match=r"cam.yaml: bad calibration: not a text file"):
        load_calibration(path)


def test_a_truncated_opencv_filestorage(tmp_path):
    import cv2

    full = tmp_path / "full.yaml"
    fs = cv2.FileStorage(str(full), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.array(K))
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.release()
    assert load_calibration(full).K[0, 0] == 500.0  # the intact file reads
    cut = tmp_path / "cut.yaml"
    text = full.read_text()
    cut.write_text(text[: text.index("data:") + 12])
    with pytest.raises(ValueError, match=r"cut.yaml: bad calibration \(opencv_filestorage\): OpenCV"):
        load_calibration(cut)


def test_a_ros_calibration_without_its_data(tmp_path):
    path = tmp_path / "ros.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "image_width": 640,
                "image_height": 480,
                "distortion_model": "plumb_bob",
                "camera_matrix": {"rows": 3, "cols": 3},
            }
        )
    )
    with pytest.raises(
        ValueError,
        match=r"ros.yaml: bad calibration \(ros_camera_info_yaml\): camera_matrix must be a mapping "
        r"with `rows`, `cols` and `data`",
    ):
        load_calibration(path)


def test_a_calibration_missing_k(tmp_path):
    path = tmp_path / "plain.yaml"
    path.write_text(yaml.safe_dump({"width": 640}))
    with pytest.raises(ValueError, match=r"plain.yaml: bad calibration \(plain\): the key 'no K' is missing"):
        load_calibration(path)


@pytest.mark.parametrize("sized", [True, False], ids=["with its image size", "without"])
def test_a_focal_length_of_1e300_is_refused_by_load_calibration(tmp_path, sized):
    """The library call refuses it, not only the pipeline's episode check: against the file's own image size when it
    gives one, against any camera's (over 1e7 px) when it does not."""
    path = tmp_path / "plain.yaml"
    size = {"width": 640, "height": 480} if sized else {}
    path.write_text(yaml.safe_dump({"K": [[1e300, 0, 319.5], [0, 1e300, 239.5], [0, 0, 1]], **size}))
    why = "implausible for a 640x480 image" if sized else "implausible for any camera"
    with pytest.raises(ValueError, match=rf"plain.yaml K: .*fx=1e\+300.*{why}"):
        load_calibration(path)


# ---------------------------------------------------------------------------------------------
# Paths and the CLI


@pytest.mark.parametrize("root", ["/tmp/${oc.env:HOME}", "/tmp/a{b}", "/tmp/a,b", "/tmp/a\nb"])
def test_storage_roots_that_a_config_layer_could_reinterpret_are_refused(root):
    with pytest.raises(ValueError, match="storage root .* contains"):
        check_storage_root(root)


def test_the_sim_generator_takes_paths_as_values(tmp_path):
    from omegaconf import OmegaConf

    from dexbev.data.sources.sim import generator_config

    source = OmegaConf.create({"task": "lift", "n_episodes": 1})
    out = tmp_path / "${oc.env:HOME}" / "work"
    cfg = generator_config(source, "panda", out, "sim_lift_panda")
    assert cfg.out_dir == str(out)  # not interpolated to the home folder
    assert OmegaConf.to_container(cfg, resolve=True)["out_dir"] == str(out)


def _cli(*args, env=None):
    import os

    return subprocess.run(
        [sys.executable, "-m", *args], capture_output=True, text=True, timeout=120, env={**os.environ, **(env or {})}
    )


def test_cli_errors_end_in_one_paragraph_and_debug_shows_the_traceback(tmp_path):
    out = _cli("dexbev.pipeline", "sim_lift_panda", "--storage", str(tmp_path), "cache.chunk_steps=0")
    assert out.returncode == 1
    assert out.stderr.startswith("error: ") and "cache.chunk_steps must be >= 1" in out.stderr
    assert "Traceback" not in out.stderr and out.stderr.strip().count("\n\n") == 0
    debug = _cli("dexbev.pipeline", "sim_lift_panda", "--storage", str(tmp_path), "--debug", "cache.chunk_steps=0")
    assert "Traceback (most recent call last)" in debug.stderr and "ConfigError" in debug.stderr
    env = _cli("dexbev.pipeline", "no_such_dataset", "--storage", str(tmp_path), env={"DEXBEV_DEBUG": "1"})
    assert "Traceback" in env.stderr and "unknown dataset 'no_such_dataset'" in env.stderr


def test_depth_estimator_modules_are_checked_before_import(tmp_path, monkeypatch):
    from dexbev.align.depth import load_depth_estimator

    marker = tmp_path / "imported"
    (tmp_path / "untrusted_net.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\n\nclass Net:\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(
        TypeError, match=r"untrusted_net defines no class Net derived from DepthEstimator; it was not imported"
    ):
        load_depth_estimator({"class": "untrusted_net:Net", "weights": "w.pt"})
    assert not marker.exists()
    with pytest.raises(ValueError, match="must be `package.module:Class`"):
        load_depth_estimator({"class": "os;rm:Net", "weights": "w.pt"})
