# @package _global_
# Lift demos on a Panda: the suite's training data (conf/dataset/templates/sim_suite.yaml).
defaults:
  - /dataset/templates/sim_suite
  - /robot@robot: panda
  - _self_

name: sim_lift_panda_100
source:
  task: lift
