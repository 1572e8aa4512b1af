# @package _global_
# The renderer check: run 8's committed `result_dexbev` (checkpoints/run8/result_dexbev/, trained on full-mesh
# renders) evaluated through the decimated renderer and robot layer on the result's own seeds (conf/eval/result.yaml),
# to compare with its committed cells. Restored, not retrained. docs/performance.md gives the command and the cells.
defaults:
  - /experiment/result_dexbev
  - override /train@train: result_6000_steps   # the recipe it was trained with (conf/train/result_6000_steps.yaml)
  - _self_

name: renderer_dexbev
restore_from: checkpoints/run8/result_dexbev
model:
  draw_robot: false                          # trained before the drawn robot was dexbev's default
