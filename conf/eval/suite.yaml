# Evaluation of the multi-task suite: one checkpoint on Lift, Stack and the pick-and-place task, each robot in the
# BEV frame of its dataset for that task. Settings as conf/eval/result.yaml. This map is the suite's one home: its
# experiments train on its datasets (`${datasets_of:${eval.tasks}}`), and conf/targets/suite.yaml checks its cells.
defaults:
  - result
  - _self_
task: null
robots: null
tasks:
  lift: {panda: sim_lift_panda_100, ur5e: sim_lift_ur5e_100}
  stack: {panda: sim_stack_panda_100, ur5e: sim_stack_ur5e_100}
  pick_place: {panda: sim_pick_place_panda_100, ur5e: sim_pick_place_ur5e_100}
