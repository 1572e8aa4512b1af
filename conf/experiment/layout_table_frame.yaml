# @package _global_
# A layout lever: the drawn-robot Dex-BEV (result_dexbev with the robot drawn under the scene) on demos whose BEV
# frame follows the table plane (conf/dataset/sim_lift_*_100_table.yaml), evaluated in the same frame. Screened on
# tuning seeds against the drawn model in the world's frame:
#   scripts/result_runs.sh outputs/result layout_table_frame          # data, training, evaluation (seeds 1000+)
#   python -m dexbev.diagnostics.layout_parts layout_table_frame --checkpoint outputs/result/training/layout_table_frame/checkpoint.pt
defaults:
  - /experiment/result_dexbev
  - _self_

name: layout_table_frame
datasets: [sim_lift_panda_100_table, sim_lift_ur5e_100_table]
model:
  draw_robot: under
eval:
  robots:
    panda: sim_lift_panda_100_table
    ur5e: sim_lift_ur5e_100_table
