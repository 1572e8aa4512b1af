# @package _global_
# The fixed-camera test (like the paper's "official checkpoint" row of Tab. 2): result_dexbev trained on 100 official
# demos per robot (fixed cameras and bases) instead of camera+layout ones, then evaluated under moved cameras (the
# `camera` condition) and `official`.
#   DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train official_dexbev
#   DAGSTER_HOME=.dagster_home DEXBEV_STORAGE=outputs/result .venv/bin/dagster asset materialize \
#     -m workflows.definitions --select sim_evaluation/official_dexbev --partition camera      # then official
defaults:
  - /experiment/result_dexbev
  - override /train@train: result_6000_steps   # the recipe it was trained with (conf/train/result_6000_steps.yaml)
  - _self_

name: official_dexbev
datasets: [sim_lift_panda_official_100, sim_lift_ur5e_official_100]
eval:
  robots:
    panda: sim_lift_panda_official_100
    ur5e: sim_lift_ur5e_official_100
model:
  draw_robot: false                          # trained before the drawn robot was dexbev's default
