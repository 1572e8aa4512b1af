# @package _global_
# A single-change probe of result_dexbev (issue 10, docs/results.md "Probes"): the same model without the BEV
# branch, so camera-view tokens with 3D positional embeddings, proprio and actions in the BEV frame.
# It separates the BEV branch from the 3D positional embeddings. Evaluated like the result models (conf/eval/result.yaml).
#   DAGSTER_HOME=.dagster_home DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/dagster asset materialize \
#     -m workflows.definitions --select training_run/probe_dexbev_no_bev
defaults:
  - /model@model: dexbev
  - /train@train: result_6000_steps
  - /eval@eval: result
  - _self_

name: probe_dexbev_no_bev
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand
model:
  bev: false
  draw_robot: false                          # no BEV to draw it in
