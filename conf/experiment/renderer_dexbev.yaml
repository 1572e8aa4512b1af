# @package _global_
# The renderer check: the committed `result_dexbev` (checkpoints/result_dexbev/, trained on full-mesh renders)
# evaluated through the decimated renderer and robot layer on the result's own seeds (conf/eval/result.yaml), to
# compare with its committed cells. Restored, not retrained. docs/performance.md gives the command and the cells.
defaults:
  - /experiment/result_dexbev
  - _self_

name: renderer_dexbev
restore_from: checkpoints/result_dexbev
