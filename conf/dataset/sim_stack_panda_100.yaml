# @package _global_
# Stack demos on a Panda: the suite's training data (conf/dataset/templates/sim_suite.yaml).
defaults:
  - /dataset/templates/sim_suite
  - /robot@robot: panda
  - _self_

name: sim_stack_panda_100
source:
  task: stack
