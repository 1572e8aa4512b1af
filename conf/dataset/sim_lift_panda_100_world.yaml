# @package _global_
# sim_lift_panda_100's demos (the same seeds and renders) in the world's BEV frame, as the result datasets had it before
# their frame followed the table: the control of the table frame's screen (conf/experiment/layout_world_frame.yaml).
defaults:
  - /dataset/sim_lift_panda_100
  - _self_

name: sim_lift_panda_100_world
bev:
  frame: roi_bottom_center
  table_camera: null
  z_min: -0.15             # the layout moves the table top between -13 and +13 cm in this frame
