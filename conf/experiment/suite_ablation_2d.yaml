# @package _global_
# The paper's 2D ablation (conf/model/ablation_2d.yaml, as result_ablation_2d) on the multi-task suite.
#   scripts/result_runs.sh outputs/result suite_ablation_2d
defaults:
  - /model@model: ablation_2d
  - /train@train: suite
  - /experiment/templates/suite
  - _self_

name: suite_ablation_2d
train:
  steps: 72130    # the suite's budget (conf/train/suite.yaml)
