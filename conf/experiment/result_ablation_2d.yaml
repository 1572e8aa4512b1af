# @package _global_
# A Lift result row: The paper's 2D ablation: camera images with a learned 2D positional embedding, proprio and actions in
# each robot's base frame.
# Trained on 100 camera+layout demos per robot (Panda, UR5e), evaluated under the four conditions.
#   .venv/bin/python -m workflows.demo --experiment result_ablation_2d --storage outputs/result
defaults:
  - /model@model: ablation_2d
  - /train@train: result
  - /eval@eval: result
  - _self_

name: result_ablation_2d
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand                        # an hour of CPU: trained when asked, not on every data change
