# @package _global_
# LeRobot's ACT (conf/model/lerobot_act.yaml) on the multi-task suite, the task one-hot as its environment
# state, cut the way a CPU user would (templates/lerobot_act_cpu.yaml: the screen's choice).
#   scripts/result_runs.sh outputs/result suite_lerobot_act
defaults:
  - /model@model: lerobot_act
  - /train@train: lerobot_suite
  - /experiment/templates/suite
  - /experiment/templates/lerobot_act_cpu
  - _self_

name: suite_lerobot_act
train:
  steps: 4781    # the suite's budget (conf/train/lerobot_suite.yaml): 160.8 CPU-min at 2.018 CPU-s a step of 32
