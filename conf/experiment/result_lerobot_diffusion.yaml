# @package _global_
# LeRobot's Diffusion Policy (conf/model/lerobot_diffusion.yaml) on the Lift result demos, the baseline a LeRobot user would
# train, under the equal CPU budget: one hour of one core, like the result experiments. Evaluated on the Lift grid.
#   scripts/result_runs.sh outputs/result result_lerobot_diffusion
defaults:
  - /model@model: lerobot_diffusion
  - /train@train: lerobot
  - /eval@eval: result
  - _self_

name: result_lerobot_diffusion
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand                        # an hour of CPU: trained when asked, not on every data change
