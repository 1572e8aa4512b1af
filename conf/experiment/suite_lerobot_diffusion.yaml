# @package _global_
# LeRobot's Diffusion Policy (conf/model/lerobot_diffusion.yaml) on the multi-task suite, the task one-hot
# as its environment state, cut the way a CPU user would (templates/lerobot_diffusion_cpu.yaml: the screen's choice).
#   scripts/result_runs.sh outputs/result suite_lerobot_diffusion
defaults:
  - /model@model: lerobot_diffusion
  - /train@train: lerobot_suite
  - /experiment/templates/suite
  - /experiment/templates/lerobot_diffusion_cpu
  - _self_

name: suite_lerobot_diffusion
train:
  steps: 3560    # the suite's budget (conf/train/lerobot_suite.yaml): 160.8 CPU-min at 2.710 CPU-s a step of 32
