# @package _global_
# Three Lift demos on a Panda under mutated cameras and layouts: the demo experiment's data (`make demo`).
defaults:
  - /dataset/templates/sim
  - /robot@robot: panda
  - _self_

name: sim_lift_panda
source:
  task: lift
  condition: camera+layout
  n_episodes: 3
