# @package _global_
# Simulated pick-and-place demos (the cube onto the plate, conf/benchmark/pick_place.yaml) on a Panda under
# camera+layout+mount: 100 episodes, part of the multi-task suite's training data (conf/experiment/suite_*.yaml). Demo
# seeds start at 600 (each task and robot has its own range, below 1000); evaluation seeds start at 1000, tuning seeds
# at 5000.
defaults:
  - /robot@robot: panda
  - /bev@bev: default
  - /temporal@temporal: default
  - /alignment@alignment: default
  - /cache@cache: default
  - _self_

name: sim_pick_place_panda_100
automation: on_demand      # 100 demos, an hour or more of CPU: built when asked (a partition added in the UI or the queue)
source:
  type: sim
  task: pick_place
  # The wrist camera's mount moves too (issue 19), drawn after the camera and layout, so each seed keeps its
  # camera+layout scene and the demo's trajectory; the same as Lift's result datasets.
  condition: camera+layout+mount
  n_episodes: 100
  seed: 600
  image_size: [128, 128]
bev:
  frame: roi_bottom_center  # both robots in the table's frame
  roi: {center: [0.0, 0.0, 0.95], size: [0.8, 0.8, 0.3]}   # world frame; its bottom face is the table top (z = 0.8)
  # Fitted to Lift (benchmarks/bev_quality.py, docs/policy.md): 0.6 m covers the cube under every layout
  # mutation, 128 cells make 4.7 mm cells (the cube ~9 px wide), and a one-cell fill closes the gaps
  # between a 128² camera's samples.
  extent: 0.6
  resolution: 128
  fill: 1
  # The layout moves the table by up to 10 cm and 5° (docs/benchmark.md) while this frame stays with the world, so the
  # table top lies between -13 and +13 cm here. Below -5 cm (the default floor) the table left the raster and the
  # BEV showed the cube on black: 17 of the first 100 camera+layout+mount demos saw < 10% of their cells (run 8).
  z_min: -0.15
cameras: {}
