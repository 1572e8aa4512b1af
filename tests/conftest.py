import atexit
import os
import shutil
import tempfile

# Headless, offline defaults for every test (must precede any mujoco import).
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("WANDB_MODE", "offline")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
# Hugging Face datasets' Arrow copies of every LeRobot dataset the tests open go to a folder of this session, deleted
# at its end, not to ~/.cache/huggingface (where they had grown to 14 GB).
_HF_CACHE = tempfile.mkdtemp(prefix="dexbev-tests-hf-")
os.environ["HF_DATASETS_CACHE"] = _HF_CACHE
atexit.register(shutil.rmtree, _HF_CACHE, True)

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


#: A small sim dataset for the data-stage tests: 2 Lift episodes on the Panda under mutated cameras and layouts.
SIM_OVERRIDES = ["source.n_episodes=2"]


@pytest.fixture(scope="session")
def sim_storage(tmp_path_factory):
    """raw -> aligned -> cache for sim_lift_panda, built once per session by the real stages."""
    from dexbev.pipeline import run

    storage = tmp_path_factory.mktemp("store")
    out = run("sim_lift_panda", storage, SIM_OVERRIDES, stages=("raw", "aligned", "cache"), progress=False)
    return storage, out


@pytest.fixture(scope="session")
def sim_cfg():
    from dexbev.data.checks import load_dataset_config

    return load_dataset_config("sim_lift_panda", SIM_OVERRIDES)
