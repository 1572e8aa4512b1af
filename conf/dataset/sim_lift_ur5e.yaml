# @package _global_
# Three Lift demos on a UR5e (Robotiq 2F-85) under mutated cameras and layouts: the demo experiment's data (`make demo`).
defaults:
  - /dataset/templates/sim
  - /robot@robot: ur5e
  - _self_

name: sim_lift_ur5e
source:
  task: lift
  condition: camera+layout
  n_episodes: 3
