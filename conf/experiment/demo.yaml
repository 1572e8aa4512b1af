# @package _global_
# The demo experiment: one policy on both sim datasets (two robots), evaluated in simulation under
# the four benchmark conditions. `make demo` runs it end to end.
defaults:
  - /model@model: small
  - /train@train: short
  - _self_

name: demo
datasets: [sim_lift_panda, sim_lift_ur5e]    # the bev_cache partitions this experiment trains on
automation: eager                            # eager: retrain when a listed cache changes; on_demand: only when asked
eval:
  task: lift
  episodes: 2                                # per robot and condition
  seed: 1000                                 # evaluation seeds start here (the demos used 0..)
  replan_steps: 4                            # actions executed from each predicted chunk before replanning
  robots:                                    # robot -> the dataset whose BEV frame and grid it is evaluated in
    panda: sim_lift_panda
    ur5e: sim_lift_ur5e
