# @package _global_
# A single-change probe of probe_dexbev_no_wrist (issue 19, docs/results.md "Run 9"): the robot drawn into the BEV
# from its model, under what the cameras saw. Run 9's grid: without wrist tokens and without the drawing the probe
# fell to 12% / 20% under camera+layout (run 6, whose BEV still held the robot's own points: 32% / 60%).
#   DEXBEV_STORAGE=outputs/result OMP_NUM_THREADS=1 .venv/bin/python -m dexbev.train probe_dexbev_no_wrist_drawn
defaults:
  - /archive/experiment/probe_dexbev_no_wrist
  - _self_

name: probe_dexbev_no_wrist_drawn
model:
  draw_robot: under
train:
  max_minutes: 90   # trained two at a time beside other work on 2 cores; the key leaves max_minutes out
