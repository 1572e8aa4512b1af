# The suite's cells (conf/eval/suite.yaml) in the frame and grid of the head-camera-only datasets (the same demos, the
# BEV built from the third-person camera alone).
defaults:
  - suite
  - _self_
tasks:
  lift: {panda: sim_lift_panda_100_head, ur5e: sim_lift_ur5e_100_head}
  stack: {panda: sim_stack_panda_100_head, ur5e: sim_stack_ur5e_100_head}
  pick_place: {panda: sim_pick_place_panda_100_head, ur5e: sim_pick_place_ur5e_100_head}
