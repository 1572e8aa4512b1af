# @package _global_
# Simulated Lift demos on a Panda under the official condition (no camera or layout mutation): the data of
# the diagnostic ladder's privileged-state step (conf/experiment/ladder_state.yaml). Demo seeds start at 0;
# evaluation seeds start at 1000.
defaults:
  - /robot@robot: panda
  - /bev@bev: default
  - /temporal@temporal: default
  - /alignment@alignment: default
  - /cache@cache: default
  - _self_

name: sim_lift_panda_official
automation: on_demand      # 100 demos, an hour or more of CPU: built when asked (a partition added in the UI or the queue)
source:
  type: sim
  task: lift
  condition: official
  n_episodes: 100
  seed: 0
  image_size: [128, 128]
bev:
  frame: roi_bottom_center
  roi: {center: [0.0, 0.0, 0.95], size: [0.8, 0.8, 0.3]}   # world frame; its bottom face is the table top (z = 0.8)
cameras: {}
