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
  frame: robot_base        # the table top lies below the base, so the height range starts lower
  z_min: -0.3
  z_max: 0.8
cameras: {}
