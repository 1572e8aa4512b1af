# @package _global_
# Issue 20 §2: LeRobot's Diffusion Policy (conf/model/lerobot_diffusion.yaml) on the multi-task suite: Lift + Stack + pick-and-place,
# Panda and UR5e together, the task's one-hot as its environment state (LeRobot's policies read no instruction);
# the equal budget of two hours of one core.
#   scripts/result_runs.sh outputs/result suite_lerobot_diffusion
defaults:
  - /model@model: lerobot_diffusion
  - /train@train: lerobot
  - /eval@eval: suite
  - _self_

name: suite_lerobot_diffusion
datasets: [sim_lift_panda_100, sim_lift_ur5e_100, sim_stack_panda_100, sim_stack_ur5e_100, sim_pick_place_panda_100, sim_pick_place_ur5e_100]
automation: on_demand                        # two hours of CPU: trained when asked
train:
  max_minutes: 120                           # the suite's equal budget: two hours of one core (docs/results.md)
