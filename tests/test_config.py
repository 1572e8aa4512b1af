from omegaconf import OmegaConf

from dexbev.config import conf_dir, load_config
from dexbev.geometry import BevGrid
from dexbev.temporal import normalize_timeline


def test_bev_defaults_agree_with_the_library():
    cfg = OmegaConf.load(conf_dir() / "bev" / "default.yaml")
    assert BevGrid(cfg.extent, cfg.resolution, cfg.z_min, cfg.z_max) == BevGrid()
    assert cfg.frame in ("robot_base", "roi_bottom_center")


def test_temporal_defaults_are_usable():
    import numpy as np

    cfg = OmegaConf.load(conf_dir() / "temporal" / "default.yaml")
    p = np.zeros((3, 1, 3))
    p[:, 0, 0] = [0.0, 0.01, 0.02]
    tau, keep = normalize_timeline(
        [0, 1, 2], p, np.tile([0, 0, 0, 1.0], (3, 1, 1)), cfg.v_std, cfg.omega_std, cfg.static, cfg.eps
    )
    assert tau[-1] == 0.02 / cfg.v_std and len(keep) == 3


def test_demo_config_composes_with_overrides():
    cfg = load_config("demo", ["cameras.front=[0,30,2.0]"])
    assert list(cfg.cameras.front) == [0, 30, 2.0] and len(cfg.cameras) == 3


def test_archived_experiments_load_by_name_and_stay_out_of_the_live_graph():
    from dexbev.config import ARCHIVE, config_names, experiment_names, load_experiment_config

    archived = config_names(ARCHIVE)
    assert len(archived) == 18 and all(name.startswith(("probe_", "screen_")) for name in archived)
    assert not set(archived) & set(experiment_names())
    assert set(experiment_names(archived=True)) == set(experiment_names()) | set(archived)
    # an archived probe of an archived probe: both layers compose
    cfg = load_experiment_config("probe_dexbev_no_wrist_drawn")
    base = load_experiment_config("probe_dexbev_no_wrist")
    assert cfg.name == "probe_dexbev_no_wrist_drawn" and cfg.model.draw_robot == "under"
    assert list(cfg.model.cameras) == list(base.model.cameras) and base.model.get("draw_robot") != "under"


def test_train_and_eval_sections_are_typed_with_one_home_per_default():
    import pytest

    from dexbev.config import NOISE_SCALE, EvalConfig, TrainConfig, experiment_names, load_experiment_config

    for name in experiment_names(archived=True):  # every shipped experiment reads as the typed configs
        exp = load_experiment_config(name)
        TrainConfig.of(exp), EvalConfig.of(exp)
    exp = OmegaConf.create({"name": "x", "train": {"steps": 100, "batch_size": 8, "lr": 1e-3, "warmup_step": 5}})
    with pytest.raises(ValueError, match=r"experiment 'x': train: unknown keys \['warmup_step'\]"):
        TrainConfig.of(exp)
    train = TrainConfig.of(OmegaConf.create({"name": "x", "train": {"steps": 100, "batch_size": 8}}))
    assert train.warmup == 10 and train.ema_decay == 0.999 and train.checkpoint_every == 200
    with pytest.raises(ValueError, match="train.lr: the flow family's AdamW needs a peak learning rate"):
        train.flow_lr()
    assert train.batch_per_process(1) == 8 and train.batch_per_process(4) == 2  # one step's batch, shared out
    with pytest.raises(ValueError, match="train.batch_size 8 does not split over 3 processes"):
        train.batch_per_process(3)
    ev = EvalConfig.of(
        OmegaConf.create({"name": "x", "eval": {"episodes": 5, "task": "lift", "robots": {"panda": "d"}}})
    )
    assert ev.noise_scale == NOISE_SCALE and ev.cells() == [("lift", "panda", "d")] and ev.seed == 1000
    with pytest.raises(ValueError, match="eval needs either task and robots, or tasks"):
        EvalConfig.of(OmegaConf.create({"name": "x", "eval": {"episodes": 5, "task": "lift"}}))
    suite = EvalConfig.of(load_experiment_config("suite_dexbev"))
    assert list(load_experiment_config("suite_dexbev").datasets) == [d for _, _, d in suite.cells()]
