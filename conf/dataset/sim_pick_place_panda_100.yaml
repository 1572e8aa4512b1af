# @package _global_
# pick-and-place demos on a Panda: the suite's training data (conf/dataset/templates/sim_suite.yaml).
defaults:
  - /dataset/templates/sim_suite
  - /robot@robot: panda
  - _self_

name: sim_pick_place_panda_100
source:
  task: pick_place
