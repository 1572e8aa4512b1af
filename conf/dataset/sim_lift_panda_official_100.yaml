# @package _global_
# sim_lift_panda_100 collected under the official condition (no camera or layout mutation): the training data of the
# fixed-camera test (like the paper's "official checkpoint" row of Tab. 2), trained on fixed cameras and bases and
# evaluated under moved ones (conf/experiment/official_*.yaml).
defaults:
  - /dataset/sim_lift_panda_100
  - _self_

name: sim_lift_panda_official_100
automation: on_demand      # 100 demos, an hour or more of CPU: built when asked (a partition added in the UI or the queue)
source:
  condition: official
