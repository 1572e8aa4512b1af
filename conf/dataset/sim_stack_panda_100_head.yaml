# @package _global_
# sim_stack_panda_100's demos (the same generated episodes, source.demos_of) with a BEV built from the third-person
# camera alone: the head-camera-only rows of the suite's table (conf/experiment/suite_*_head.yaml), for setups with
# no wrist camera. The wrist camera stays in the aligned store; the cache holds no camera views.
defaults:
  - /dataset/sim_stack_panda_100
  - _self_

name: sim_stack_panda_100_head
source:
  demos_of: sim_stack_panda_100
bev:
  cameras: [agentview]
cache:
  views: false   # the BEV-only model reads no camera views: a third of the cache's size
