# @package _global_
# A single-change probe of result_ablation_2d (issue 10, docs/results.md "Run 6"): the 2D ablation without its wrist
# camera, so its only view is the third-person camera that the `camera` condition moves. The paper's 2D ablation
# falls below 10% under mutated cameras and layout (its Tab. 2); ours keeps 70-74% with the wrist camera. This tests whether the wrist
# view, which no mutation changes relative to the gripper, is what carries it.
#   DAGSTER_HOME=.dagster_home DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/dagster asset materialize \
#     -m workflows.definitions --select training_run/probe_ablation_no_wrist
defaults:
  - /model@model: ablation_2d
  - /train@train: result_6000_steps
  - /eval@eval: result
  - _self_

name: probe_ablation_no_wrist
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand
model:
  cameras: [agentview]
