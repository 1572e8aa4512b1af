# @package _global_
# sim_lift_panda's demos with a BEV from the third-person camera alone: the small case of the suite's *_head
# datasets. `source.demos_of` reads sim_lift_panda's raw and aligned stores (nothing is generated, ingested or
# aligned again); only the BEV cache is this dataset's own.
defaults:
  - /dataset/sim_lift_panda
  - _self_

name: sim_lift_panda_head
automation: on_demand     # no experiment of `make demo` reads it: built when asked, so `make ui` starts nothing
source:
  demos_of: sim_lift_panda
bev:
  cameras: [agentview]
cache:
  views: false   # a BEV-only model reads no camera views
