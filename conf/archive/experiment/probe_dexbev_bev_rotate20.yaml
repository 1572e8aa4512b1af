# @package _global_
# A single-change probe of result_dexbev_bev (issue 37, docs/results/2026-12-24_layout-parts.md): the whole BEV scene
# turned by up to 20 degrees in training instead of 10 (twice the layout's relative turn of base and table), with the
# same 10 cm shift. Screened beside result_dexbev_bev on tuning seeds:
#   DEXBEV_ARCHIVE=1 DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train probe_dexbev_bev_rotate20
#   DEXBEV_ARCHIVE=1 .venv/bin/python -m dexbev.diagnostics.layout_parts probe_dexbev_bev_rotate20 \
#     --checkpoint outputs/result/training/probe_dexbev_bev_rotate20/checkpoint.pt --episodes 50 --conditions official,layout
defaults:
  - /experiment/result_dexbev_bev
  - _self_

name: probe_dexbev_bev_rotate20
train:
  augment:
    bev_rotate_deg: 20
  steps: 6000                 # as result_dexbev_bev had then (it now trains 9000)
