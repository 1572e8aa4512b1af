# @package _global_
# A Lift result row: Dex-BEV with the BEV branch only: BEV tokens with their 3D positional embedding, language and proprio
# tokens.
# Trained on 100 camera+layout demos per robot (Panda, UR5e), evaluated under the four conditions.
#   .venv/bin/python -m workflows.demo --experiment result_dexbev_bev --storage outputs/result
defaults:
  - /model@model: dexbev_bev
  - /train@train: result
  - /eval@eval: result
  - _self_

name: result_dexbev_bev
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand                        # an hour of CPU: trained when asked, not on every data change
model:
  bev_patch: 8                               # 128² BEV over 0.6 m -> 16x16 tokens of 3.75 cm
