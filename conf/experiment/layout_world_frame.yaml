# @package _global_
# The control of layout_table_frame: the same model, budget, demo seeds and renders, with the BEV frame left with the
# world (conf/dataset/sim_lift_*_100_world.yaml), so the two differ in the frame alone.
#   scripts/result_runs.sh outputs/result layout_world_frame
defaults:
  - /experiment/layout_table_frame
  - _self_

name: layout_world_frame
datasets: [sim_lift_panda_100_world, sim_lift_ur5e_100_world]
eval:
  robots:
    panda: sim_lift_panda_100_world
    ur5e: sim_lift_ur5e_100_world
