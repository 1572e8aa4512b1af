# @package _global_
# sim_lift_panda_100's demos (the same seeds, regenerated: the aligned stage differs) in a BEV frame that follows the
# table: the RoI's bottom centre moved onto the table plane the agentview camera sees in each episode
# (bev.frame: table), so the table's height and tilt leave the frame and its top is z = 0 in every episode.
defaults:
  - /dataset/sim_lift_panda_100
  - _self_

name: sim_lift_panda_100_table
bev:
  frame: table
  table_camera: agentview
  z_min: -0.05             # the table top is z = 0 in this frame, whatever the layout
