# @package _global_
# The privileged-state reference of the result (object pose + proprio, the same flow head and controller as
# the vision policies), on the same 100 camera+layout demos per robot. Its checkpoint, committed as
# checkpoints/run6/result_state.pt, is where `make demo`'s policy starts (conf/experiment/demo.yaml).
#   .venv/bin/python -m workflows.demo --experiment result_state --storage outputs/result
defaults:
  - /model@model: state
  - /train@train: state
  - /eval@eval: result
  - _self_

name: result_state
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand
