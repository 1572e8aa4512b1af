# @package _global_
# 100 Lift demos on a Panda under the official condition (no camera or layout mutation): the data of the
# diagnostic ladder's privileged-state step (conf/experiment/ladder_state.yaml).
defaults:
  - /dataset/templates/sim
  - /robot@robot: panda
  - _self_

name: sim_lift_panda_official
automation: on_demand      # 100 demos, an hour or more of CPU: built when asked (a partition added in the UI or the queue)
source:
  task: lift
  condition: official
  n_episodes: 100
