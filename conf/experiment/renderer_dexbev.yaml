# @package _global_
# Issue 35's check that nothing was lost: the committed `result_dexbev` (checkpoints/result_dexbev/, trained on
# full-mesh renders) evaluated through today's renderer (decimated meshes) and robot layer (decimated surface) on the
# result's own seeds, 1000..1049 per robot (conf/eval/result.yaml), to compare with its committed cells in
# docs/results.md. Restored, not retrained. docs/performance.md gives the command and the cells.
defaults:
  - /experiment/result_dexbev
  - _self_

name: renderer_dexbev
restore_from: checkpoints/result_dexbev
