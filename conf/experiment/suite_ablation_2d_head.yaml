# @package _global_
# Issue 20 §3: the 2D ablation with the third-person camera only (model.cameras: [agentview]) on the multi-task
# suite, as suite_ablation_2d otherwise. It reads no BEV, so it trains on the suite's caches as they are.
#   scripts/result_runs.sh outputs/result suite_ablation_2d_head
defaults:
  - /model@model: ablation_2d
  - /train@train: result
  - /eval@eval: suite
  - _self_

name: suite_ablation_2d_head
datasets: [sim_lift_panda_100, sim_lift_ur5e_100, sim_stack_panda_100, sim_stack_ur5e_100, sim_pick_place_panda_100, sim_pick_place_ur5e_100]
automation: on_demand                        # two hours of CPU: trained when asked
model:
  cameras: [agentview]
train:
  steps: 24000
  max_minutes: 120                           # the suite's equal budget: two hours of one core (docs/results.md)
