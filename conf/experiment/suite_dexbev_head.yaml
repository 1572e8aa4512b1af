# @package _global_
# Dex-BEV with the third-person camera only, on the multi-task suite. With no wrist camera there are no
# wrist view tokens to keep, and third-person view tokens break under a moved camera, so the model is the BEV-only
# one (conf/model/dexbev_bev.yaml) on the head-camera datasets.
#   scripts/result_runs.sh outputs/result suite_dexbev_head
defaults:
  - /model@model: dexbev_bev
  - /train@train: suite
  - /experiment/templates/suite
  - override /eval@eval: suite_head
  - _self_

name: suite_dexbev_head
model:
  bev_patch: 8                               # 128² BEV over 0.6 m -> 16x16 tokens of 3.75 cm
train:
  steps: 39305    # the suite's budget (conf/train/suite.yaml)
