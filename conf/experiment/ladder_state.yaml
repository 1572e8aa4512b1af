# @package _global_
# Diagnostic ladder, step 2: learning and control without vision. A privileged-state policy (object pose +
# proprio, the same flow head and ChunkTracker as the vision policies) must reach >= 90% on Lift `official`.
#   .venv/bin/python -m workflows.demo --experiment ladder_state --storage outputs/ladder
defaults:
  - /model@model: state
  - /train@train: state
  - _self_

name: ladder_state
datasets: [sim_lift_panda_official]
automation: on_demand                        # a diagnostic: run when asked, not on every data change
eval:
  task: lift
  episodes: 50                               # per robot and condition
  seed: 1000                                 # evaluation seeds: 1000.. (dexbev/protocol/seeds.py)
  replan_steps: 8
  noise_scale: 1.0                           # the flow's starting noise as trained (conf/eval's lower temperature is for the result)
  workers: 2
  control: {rate: 0.1, lag_m: 0.01, grip_margin: 0.1}
  robots:
    panda: sim_lift_panda_official
