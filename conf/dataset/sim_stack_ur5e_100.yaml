# @package _global_
# Stack demos on a UR5e (Robotiq 2F-85): the suite's training data (conf/dataset/templates/sim_suite.yaml).
defaults:
  - /dataset/templates/sim_suite
  - /robot@robot: ur5e
  - _self_

name: sim_stack_ur5e_100
source:
  task: stack
