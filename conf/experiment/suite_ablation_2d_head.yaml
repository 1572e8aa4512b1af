# @package _global_
# The 2D ablation with the third-person camera only (model.cameras: [agentview]) on the multi-task suite:
# the head-camera row that the BEV-only model is compared with.
#   scripts/result_runs.sh outputs/result suite_ablation_2d_head
defaults:
  - /model@model: ablation_2d
  - /train@train: suite
  - /experiment/templates/suite
  - _self_

name: suite_ablation_2d_head
model:
  cameras: [agentview]
train:
  steps: 104838    # the suite's budget (conf/train/suite.yaml)
