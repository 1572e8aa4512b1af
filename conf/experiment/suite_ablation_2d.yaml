# @package _global_
# Issue 20 §2: the paper's 2D ablation (conf/model/ablation_2d.yaml, as result_ablation_2d) on the multi-task suite:
# Lift + Stack + pick-and-place, Panda and UR5e together, the instruction picking the task; two hours of one core.
#   scripts/result_runs.sh outputs/result suite_ablation_2d
defaults:
  - /model@model: ablation_2d
  - /train@train: result
  - /eval@eval: suite
  - _self_

name: suite_ablation_2d
datasets: [sim_lift_panda_100, sim_lift_ur5e_100, sim_stack_panda_100, sim_stack_ur5e_100, sim_pick_place_panda_100, sim_pick_place_ur5e_100]
automation: on_demand                        # two hours of CPU: trained when asked
train:
  steps: 24000
  max_minutes: 120                           # the suite's equal budget: two hours of one core (docs/results.md)
