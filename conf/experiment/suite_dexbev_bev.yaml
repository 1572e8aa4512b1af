# @package _global_
# Dex-BEV with the BEV branch only on the multi-task suite: both cameras reach the policy through the BEV alone, with
# the robot drawn in (conf/model/dexbev_bev.yaml). On Lift it was the best model in 10 of 12 cells, and it is the
# purest test of the method: no view tokens that a moved camera or wrist mount could change.
#   scripts/result_runs.sh outputs/result suite_dexbev_bev
defaults:
  - /model@model: dexbev_bev
  - /train@train: suite
  - /experiment/templates/suite
  - _self_

name: suite_dexbev_bev
model:
  bev_patch: 8                               # 128² BEV over 0.6 m -> 16x16 tokens of 3.75 cm
train:
  steps: 41711    # the suite's budget (conf/train/suite.yaml)
