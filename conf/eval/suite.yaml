# Evaluation of the multi-task suite (issue 20, conf/experiment/suite_*.yaml): one checkpoint on Lift, Stack and the
# pick-and-place task, 50 episodes per task, robot and condition on seeds 1000.. (every demo seed is below 1000;
# tuning screens use 5000..), each robot in the BEV frame of its dataset for that task. Settings as conf/eval/result.yaml.
defaults:
  - result
  - _self_
tasks:
  lift: {panda: sim_lift_panda_100, ur5e: sim_lift_ur5e_100}
  stack: {panda: sim_stack_panda_100, ur5e: sim_stack_ur5e_100}
  pick_place: {panda: sim_pick_place_panda_100, ur5e: sim_pick_place_ur5e_100}
