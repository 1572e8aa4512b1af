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
train:
  augment:                                   # the layout's SE(2) range (issue 37): the BEV-only model sees the cube only
    bev_shift_m: 0.10                        # through its cells, so the whole scene moves by up to 10 cm and turns by
    bev_rotate_deg: 10                       # up to 10 degrees in training, with proprio, actions and poses
  # The wider augmentation needs more steps (screened on tuning seeds, probe_dexbev_bev_steps9000): 9000 of this
  # cheaper model take about 40 CPU-min on one thread, inside the result models' 45-min budget (max_minutes), as the
  # drawn dexbev's 6000 do.
  steps: 9000
