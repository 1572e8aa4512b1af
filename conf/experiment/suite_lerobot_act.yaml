# @package _global_
# LeRobot's ACT (conf/model/lerobot_act.yaml) on the multi-task suite, the task one-hot as its environment
# state.
#   scripts/result_runs.sh outputs/result suite_lerobot_act
defaults:
  - /model@model: lerobot_act
  - /train@train: lerobot_suite
  - /experiment/templates/suite
  - _self_

name: suite_lerobot_act
train:
  steps: 9696    # the suite's budget (conf/train/lerobot_suite.yaml)
