# @package _global_
# result_dexbev (run 3) with a peak learning rate of 1e-3 instead of 3e-4 (issue 10, docs/results.md "Run 4"), the
# change that probe_ablation_lr found: at 3e-4 every vision model's loss fell along the same curve whatever its
# inputs, and was still falling when the schedule ended. One thread, one core-hour (the schedule is shortened to the
# budget after timing the first steps, dexbev/train.py).
#   DAGSTER_HOME=.dagster_home DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/dagster asset materialize \
#     -m workflows.definitions --select training_run/probe_dexbev_lr
defaults:
  - /model@model: dexbev
  - /train@train: result
  - /eval@eval: result
  - _self_

name: probe_dexbev_lr
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand
model:
  bev_patch: 8
  fusion_per_branch: true
train:
  lr: 1.0e-3
  max_minutes: 60
