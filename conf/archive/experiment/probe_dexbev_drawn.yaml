# @package _global_
# A single-change probe of result_dexbev (issue 19, docs/results.md "Run 9"): the robot drawn into the BEV from its
# model, under what the cameras saw, as the BEV-only model reads it (conf/model/dexbev_bev.yaml). Run 9's grid: the
# BEV-only model with the drawing beat result_dexbev without it on the UR5e in every cell; without the drawing
# nothing in the BEV shows the hand beside the cube (run 8). Screened on tuning seeds.
#   DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train probe_dexbev_drawn
defaults:
  - /experiment/result_dexbev
  - override /train@train: result_6000_steps   # the recipe it was trained with (conf/train/result_6000_steps.yaml)
  - _self_

name: probe_dexbev_drawn
model:
  draw_robot: under
train:
  max_minutes: 90   # trained two at a time beside other work on 2 cores; the key leaves max_minutes out
