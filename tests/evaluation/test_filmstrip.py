"""A filmstrip replays an evaluation's own episode: the same outcome as its row, and the frames the policy read."""

from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image

import dexbev.evaluation.runner as runner
from dexbev.config import load_experiment_config
from dexbev.evaluation import filmstrip

CHECKPOINT = Path(__file__).parents[2] / "checkpoints" / "result_dexbev" / "checkpoint.pt"
ONE_ROBOT = ["eval.episodes=1", "eval.workers=1", "~eval.robots", "+eval.robots={panda: sim_lift_panda_100}"]


def test_a_filmstrip_episode_is_the_evaluations_episode(tmp_path):
    exp = load_experiment_config("result_dexbev", ONE_ROBOT)
    (job,) = runner.eval_jobs(exp, str(CHECKPOINT), "camera+layout")
    (row,) = runner.run_episodes(job)
    result, frames = filmstrip.record(replace(job, seeds=(row["seed"],)), row["seed"])
    assert (result.success, result.steps) == (row["success"], row["steps"])
    assert result.min_tcp_object_m == row["min_tcp_object_m"] and result.max_object_lift_m == row["max_object_lift_m"]
    # One frame per replanning (every eval.replan_steps steps, from step 0), each with the BEV the policy read.
    assert [f.step for f in frames] == list(range(0, row["steps"], int(exp.eval.replan_steps)))[: len(frames)]
    assert len(frames) >= row["steps"] // int(exp.eval.replan_steps)
    assert set(frames[0].images) == {"agentview", "robot0_eye_in_hand"}
    assert all(f.bev is not None and f.bev.dtype == np.uint8 and f.bev.shape[-1] == 3 for f in frames)

    title = f"seed {row['seed']}: {filmstrip.outcome_text(result)}"
    assert ("success" if row["success"] else "failure") in title and "closest TCP-object" in title
    png = filmstrip.filmstrip(frames, title, tmp_path / "episode.png", columns=4)
    width, height = Image.open(png).size
    assert width > height > 0  # 4 columns of 3 rows (two cameras and the BEV)
    gif = Image.open(filmstrip.write_gif(frames, tmp_path / "episode.gif"))
    assert gif.n_frames == len(frames) and gif.size[0] == 3 * gif.size[1]  # two cameras and the BEV, side by side
