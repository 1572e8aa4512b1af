# @package _global_
# Issue 20 §2: the multi-task suite, LIBERO-style. One Dex-BEV checkpoint on Lift + Stack + pick-and-place, the Panda
# and the UR5e together (100 camera+layout+mount demos per task and robot), the instruction picking the task.
# The model is result_dexbev's, with the robot drawn under the scene (issue 19's lever, run 9: 100% / 89% of official
# kept under camera+layout+mount). Two hours of one core, the most the issue allows (docs/results.md, session 3: one
# hour fits about 5100 steps of batch 32 here, two passes over the suite's 77 k frames).
#   scripts/result_runs.sh outputs/result suite_dexbev
defaults:
  - /model@model: dexbev
  - /train@train: result
  - /eval@eval: suite
  - _self_

name: suite_dexbev
datasets: [sim_lift_panda_100, sim_lift_ur5e_100, sim_stack_panda_100, sim_stack_ur5e_100, sim_pick_place_panda_100, sim_pick_place_ur5e_100]
automation: on_demand                        # two hours of CPU: trained when asked
model:
  bev_patch: 8                               # 128² BEV over 0.6 m -> 16x16 tokens of 3.75 cm
  fusion_per_branch: true
  cameras: [robot0_eye_in_hand]
  tcp_embedding: true
  bev_tcp_embedding: true
  draw_robot: under
train:
  steps: 24000
  max_minutes: 120                           # the suite's equal budget: two hours of one core (docs/results.md)
