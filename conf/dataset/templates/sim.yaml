# @package _global_
# A simulated dataset: the scripted expert's demos of one benchmark task on one robot, generated on demand by
# dexbev.sim.generate. A dataset names its robot (`/robot@robot: <name>` in its defaults) and its task, condition and
# size; its seeds are its own block, computed from those four (dexbev/protocol/seeds.py), above every evaluation and
# tuning seed.
defaults:
  - /bev@bev: default
  - /temporal@temporal: default
  - /alignment@alignment: default
  - /cache@cache: default
  - _self_

source:
  type: sim
  seed: ${demo_seed:${source.task},${robot.name},${source.condition},${source.n_episodes}}
  image_size: [128, 128]
bev:
  frame: roi_bottom_center  # every robot in the table's frame: one policy serves them all in one frame
  roi: {center: [0.0, 0.0, 0.95], size: [0.8, 0.8, 0.3]}   # world frame; its bottom face is the table top (z = 0.8)
cameras: {}                 # per-camera settings: calibration file, depth_scale, extrinsic override
