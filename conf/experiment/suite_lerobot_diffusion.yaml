# @package _global_
# LeRobot's Diffusion Policy (conf/model/lerobot_diffusion.yaml) on the multi-task suite, the task one-hot
# as its environment state.
#   scripts/result_runs.sh outputs/result suite_lerobot_diffusion
defaults:
  - /model@model: lerobot_diffusion
  - /train@train: lerobot_suite
  - /experiment/templates/suite
  - _self_

name: suite_lerobot_diffusion
train:
  steps: 6693    # the suite's budget (conf/train/lerobot_suite.yaml)
