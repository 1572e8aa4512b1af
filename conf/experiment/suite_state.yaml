# @package _global_
# The no-vision reference of the suite's table: the privileged-state policy (proprio + the simulator's object
# poses, conf/model/state.yaml) on the suite's demos. Its MLP finishes its steps long before the budget.
#   scripts/result_runs.sh outputs/result suite_state
defaults:
  - /model@model: state
  - /train@train: state
  - /experiment/templates/suite
  - _self_

name: suite_state
