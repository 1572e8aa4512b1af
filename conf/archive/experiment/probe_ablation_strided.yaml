# @package _global_
# A single-change probe of result_ablation_2d (issue 10, docs/results.md "Run 4"): its per-view backbone is the
# strided CNN (a 4-pixel patch stem, then two stride-2 3x3 conv stages, 16/32/128 channels) instead of one
# 16-pixel patch embedding of 16 channels. It tests whether the vision models' precision (about 1.7 cm against the
# state policy's 1.2 cm, python -m dexbev.diagnostics.chunk_fit) is lost in the image stem.
#   DAGSTER_HOME=.dagster_home DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/dagster asset materialize \
#     -m workflows.definitions --select training_run/probe_ablation_strided
defaults:
  - /model@model: ablation_2d
  - /train@train: result_6000_steps
  - /eval@eval: result
  - _self_

name: probe_ablation_strided
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand
model:
  backbone: strided_cnn
  channels: [16, 32, 128]
