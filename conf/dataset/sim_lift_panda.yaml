# @package _global_
# Simulated Lift demos: the scripted expert on a Panda, under mutated cameras and layouts.
defaults:
  - /robot@robot: panda
  - /bev@bev: default
  - /temporal@temporal: default
  - /alignment@alignment: default
  - /cache@cache: default
  - _self_

name: sim_lift_panda
source:
  type: sim                # generated on demand by dexbev.sim.generate
  task: lift
  condition: camera+layout
  n_episodes: 3
  seed: 0
  image_size: [128, 128]
bev:
  frame: roi_bottom_center
  roi: {center: [0.0, 0.0, 0.95], size: [0.8, 0.8, 0.3]}   # world frame; its bottom face is the table top (z = 0.8)
cameras: {}                # per-camera settings: calibration file, depth_scale, extrinsic override
