# @package _global_
# Issue 20 §3: Dex-BEV with the third-person camera only, on the multi-task suite. With no wrist camera there are no
# view tokens to keep (run 7c: agentview tokens broke under a moved camera), so the model is the BEV-only one
# (conf/model/dexbev_bev.yaml: the robot drawn under the scene), on caches whose BEV is built from agentview alone
# (the *_head datasets: the suite's demos, bev.cameras: [agentview]). Two hours of one core.
#   scripts/result_runs.sh outputs/result suite_dexbev_head
defaults:
  - /model@model: dexbev_bev
  - /train@train: result
  - /eval@eval: suite
  - _self_

name: suite_dexbev_head
datasets: [sim_lift_panda_100_head, sim_lift_ur5e_100_head, sim_stack_panda_100_head, sim_stack_ur5e_100_head, sim_pick_place_panda_100_head, sim_pick_place_ur5e_100_head]
automation: on_demand                        # two hours of CPU: trained when asked
model:
  bev_patch: 8                               # 128² BEV over 0.6 m -> 16x16 tokens of 3.75 cm
train:
  steps: 24000
  max_minutes: 120                           # the suite's equal budget: two hours of one core (docs/results.md)
eval:
  tasks:
    lift: {panda: sim_lift_panda_100_head, ur5e: sim_lift_ur5e_100_head}
    stack: {panda: sim_stack_panda_100_head, ur5e: sim_stack_ur5e_100_head}
    pick_place: {panda: sim_pick_place_panda_100_head, ur5e: sim_pick_place_ur5e_100_head}
