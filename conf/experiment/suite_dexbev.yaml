# @package _global_
# The paper's policy on the multi-task suite (LIBERO-style): one Dex-BEV checkpoint on Lift, Stack and
# pick-and-place, the Panda and the UR5e together, the instruction picking the task. The model is result_dexbev's with
# the robot drawn under the scene, the lever that made it hold when the wrist mount moves (docs/results/).
#   scripts/result_runs.sh outputs/result suite_dexbev
defaults:
  - /model@model: dexbev
  - /train@train: suite
  - /experiment/templates/suite
  - _self_

name: suite_dexbev
model:
  bev_patch: 8                               # 128² BEV over 0.6 m -> 16x16 tokens of 3.75 cm
  fusion_per_branch: true
  cameras: [robot0_eye_in_hand]
  tcp_embedding: true
  bev_tcp_embedding: true
  draw_robot: under
train:
  steps: 23234    # the suite's budget (conf/train/suite.yaml)
