# @package _global_
# Issue 20 §3: the no-vision reference of the suite's table. The privileged-state policy (proprio + the simulator's
# object poses, one slot per object name over the three tasks, zeros where a task has none; the same flow-matching
# head and controller as the vision policies) on the suite's demos, evaluated in the suite's cells.
#   scripts/result_runs.sh outputs/result suite_state
defaults:
  - /model@model: state
  - /train@train: state
  - /eval@eval: suite
  - _self_

name: suite_state
datasets: [sim_lift_panda_100, sim_lift_ur5e_100, sim_stack_panda_100, sim_stack_ur5e_100, sim_pick_place_panda_100, sim_pick_place_ur5e_100]
automation: on_demand
train:
  max_minutes: 120                           # the suite's budget; its MLP finishes its steps long before
