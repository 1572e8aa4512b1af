# @package _global_
# A single-change probe of result_dexbev_bev (issue 37, docs/results/2026-12-24_layout-parts.md): 9000 training steps
# instead of the result models' 6000, with its 10 cm / 10 degree scene augmentation. Its loss (0.264) is above the 3 cm
# shift's (0.246): this asks whether the wider augmentation leaves the Panda's grasps underfitted at 6000 steps.
#   DEXBEV_ARCHIVE=1 DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train probe_dexbev_bev_steps9000
#   DEXBEV_ARCHIVE=1 .venv/bin/python -m dexbev.diagnostics.layout_parts probe_dexbev_bev_steps9000 \
#     --checkpoint outputs/result/training/probe_dexbev_bev_steps9000/checkpoint.pt --episodes 50 --conditions official,layout
defaults:
  - /experiment/result_dexbev_bev
  - _self_

name: probe_dexbev_bev_steps9000
train:
  steps: 9000
  max_minutes: 70
