# @package _global_
# A single-change probe of result_dexbev_bev (issue 37, docs/results/2026-12-24_layout-parts.md): the whole BEV scene
# turned by up to 5 degrees in training instead of 10, with the same 10 cm shift. On tuning seeds the 10 degree turn
# took the UR5e's `layout` from 70% to 86% and the Panda's from 78% to 66% against the shift alone; this is the half.
#   DEXBEV_ARCHIVE=1 DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train probe_dexbev_bev_rotate5
#   DEXBEV_ARCHIVE=1 .venv/bin/python -m dexbev.diagnostics.layout_parts probe_dexbev_bev_rotate5 \
#     --checkpoint outputs/result/training/probe_dexbev_bev_rotate5/checkpoint.pt --episodes 50 --conditions official,layout
defaults:
  - /experiment/result_dexbev_bev
  - _self_

name: probe_dexbev_bev_rotate5
train:
  augment:
    bev_rotate_deg: 5
  steps: 6000                 # as result_dexbev_bev had then (it now trains 9000)
