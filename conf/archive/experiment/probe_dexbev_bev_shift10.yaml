# @package _global_
# A single-change probe of result_dexbev_bev (issue 37, docs/results/2026-12-24_layout-parts.md): the whole BEV scene
# shifted by up to 10 cm in training (the layout's translation range) instead of 3 cm, with proprio, actions and poses
# moved with it. Screened on tuning seeds:
#   DEXBEV_ARCHIVE=1 DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=2 .venv/bin/python -m dexbev.train probe_dexbev_bev_shift10
#   DEXBEV_ARCHIVE=1 .venv/bin/python -m dexbev.diagnostics.layout_parts probe_dexbev_bev_shift10 \
#     --checkpoint outputs/result/training/probe_dexbev_bev_shift10/checkpoint.pt --episodes 50 --conditions official,layout
# result_dexbev_bev as it was then (before its turn and its 9000 steps), spelled out.
defaults:
  - /model@model: dexbev_bev
  - /train@train: result_6000_steps
  - /eval@eval: result
  - _self_

name: probe_dexbev_bev_shift10
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand
model:
  bev_patch: 8
train:
  augment:
    bev_shift_m: 0.10
