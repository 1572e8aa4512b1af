"""The BEV frame in closed loop: ``bev.frame: table`` follows the table each observation shows, as the aligned stage
places each demo's frame, and holds between renders."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.policies.frames import bev_frame

ROI = {"center": [0.0, 0.0, 0.95], "size": [0.8, 0.8, 0.3]}


def test_the_table_frame_follows_each_episodes_table_and_holds_between_renders():
    from dexbev.sim.benchmark import BenchmarkEnv

    frame = bev_frame({"frame": "table", "roi": ROI, "table_camera": "agentview"})
    with pytest.raises(ValueError, match=r"the first observation needs depth\['agentview'\]"):
        frame({"depth": {}})
    with BenchmarkEnv("lift", "ur5e", image_size=(128, 128)) as env:
        for seed in (5010, 5011):
            T = frame(env.reset(seed, "layout.table_tilt"))
            rotation = env.perturbation.scene.rotation_deg
            n_true = Rotation.from_euler("xyz", rotation, degrees=True).as_matrix()[:, 2]
            assert np.degrees(np.arccos(np.clip(T[:3, 2] @ n_true, -1, 1))) < 0.5
            assert abs(n_true @ (T[:3, 3] - np.asarray(env.env.table_offset))) < 0.005
            obs, _ = env.step(np.zeros(env.env.action_dim), render=False)
            assert frame(obs) is T  # no depth between renders: the episode's frame holds
