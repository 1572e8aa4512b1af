# @package _global_
# A single-change probe of result_ablation_2d (issue 10, docs/results.md "Run 4"): a peak learning rate of 1e-3
# instead of 3e-4, for the same 6000 steps. At 3e-4 the 2D ablation, dexbev and the strided-stem probe lost along
# the same curve whatever their inputs, still falling when the schedule ended: is the vision models' precision
# (about 1.7 cm, python -m dexbev.chunk_fit) limited by how far the optimiser gets in one core-hour?
#   DAGSTER_HOME=.dagster_home DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/dagster asset materialize \
#     -m workflows.definitions --select training_run/probe_ablation_lr
defaults:
  - /model@model: ablation_2d
  - /train@train: result
  - /eval@eval: result
  - _self_

name: probe_ablation_lr
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand
train:
  lr: 1.0e-3
