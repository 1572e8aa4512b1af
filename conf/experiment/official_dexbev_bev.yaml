# @package _global_
# The fixed-camera test (like the paper's "official checkpoint" row of Tab. 2) for the BEV branch alone:
# result_dexbev_bev trained on 100 official demos per robot (fixed cameras and bases), evaluated under `camera` and
# `official`. It separates the BEV branch from the view branch in official_dexbev's collapse under moved cameras.
#   DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train official_dexbev_bev
#   DAGSTER_HOME=.dagster_home DEXBEV_STORAGE=outputs/result .venv/bin/dagster asset materialize \
#     -m workflows.definitions --select sim_evaluation/official_dexbev_bev --partition camera      # then official
# Its own model and training settings, not result_dexbev_bev's: that row's SE(2) scene augmentation and 9000 steps came
# after this checkpoint (issue 37), and this row is trained on fixed cameras and bases.
defaults:
  - /model@model: dexbev_bev
  - /train@train: result_6000_steps
  - /eval@eval: result
  - _self_

name: official_dexbev_bev
datasets: [sim_lift_panda_official_100, sim_lift_ur5e_official_100]
automation: on_demand
model:
  bev_patch: 8                               # 128² BEV over 0.6 m -> 16x16 tokens of 3.75 cm
eval:
  robots:
    panda: sim_lift_panda_official_100
    ur5e: sim_lift_ur5e_official_100
