# @package _global_
# Simulated Lift demos on a UR5e (Robotiq 2F-85), same protocol as sim_lift_panda.
defaults:
  - /robot@robot: ur5e
  - /bev@bev: default
  - /temporal@temporal: default
  - /alignment@alignment: default
  - /cache@cache: default
  - _self_

name: sim_lift_ur5e
source:
  type: sim
  task: lift
  condition: camera+layout
  n_episodes: 3
  seed: 100
  image_size: [128, 128]
bev:
  frame: roi_bottom_center  # the table's frame, as sim_lift_panda: one policy serves both robots in one frame
  roi: {center: [0.0, 0.0, 0.95], size: [0.8, 0.8, 0.3]}   # world frame; its bottom face is the table top (z = 0.8)
cameras: {}
