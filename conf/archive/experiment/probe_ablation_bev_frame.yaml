# @package _global_
# A single-change probe of result_ablation_2d (issue 10, docs/results.md "Probes"): the 2D ablation with
# proprio and actions in the shared BEV frame instead of each robot's base frame. It separates the frame
# from the inputs. Evaluated like the result models (conf/eval/result.yaml).
#   DAGSTER_HOME=.dagster_home DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/dagster asset materialize \
#     -m workflows.definitions --select training_run/probe_ablation_bev_frame
defaults:
  - /model@model: ablation_2d
  - /train@train: result_6000_steps
  - /eval@eval: result
  - _self_

name: probe_ablation_bev_frame
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand
model:
  frame: bev
