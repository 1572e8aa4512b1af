# @package _global_
# The longer row: result_lerobot_diffusion (LeRobot's Diffusion Policy on the Lift result demos) with only its budget
# changed, from one hour of one core to eight, so its loss can plateau. The rate of the budget fits the schedule
# (dexbev/policies/lerobot/training.py: timed on the first steps); the run keeps a resume state every train.checkpoint_every steps and goes on
# from it in a later run (the clock counts across resumes). Evaluated on the Lift grid, beside the equal-budget row.
#   scripts/result_runs.sh outputs/result result_lerobot_diffusion_long
defaults:
  - /experiment/result_lerobot_diffusion
  - _self_

name: result_lerobot_diffusion_long
train:
  max_minutes: 480
