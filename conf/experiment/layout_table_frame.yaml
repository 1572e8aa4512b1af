# @package _global_
# Issue 37's drawn-robot Dex-BEV: result_dexbev with the robot drawn under the scene, on the result's demos, whose BEV
# frame follows the table plane (bev.frame: table, conf/dataset/templates/sim_suite.yaml), and evaluated in the same
# frame. Screened on tuning seeds, then its grid on seeds 1000+ (docs/results/2026-12-24_layout-parts.md):
#   scripts/result_runs.sh outputs/result layout_table_frame          # data, training, evaluation (seeds 1000+)
#   python -m dexbev.diagnostics.layout_parts layout_table_frame --checkpoint checkpoints/layout_table_frame/checkpoint.pt
defaults:
  - /experiment/result_dexbev
  - override /train@train: result_6000_steps   # the recipe it was trained with (conf/train/result_6000_steps.yaml)
  - _self_

name: layout_table_frame
model:
  draw_robot: under
