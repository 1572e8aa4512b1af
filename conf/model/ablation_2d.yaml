# The paper's 2D ablation: camera images only (no vertex maps, no spectra, no BEV image; a learned 2D
# positional embedding per token), proprioception and actions in each robot's base frame (X-VLA's
# convention). Everything else as conf/model/dexbev.yaml.
defaults:
  - dexbev
  - _self_
bev: false
draw_robot: false         # no BEV to draw it in (and the key its checkpoints were made with)
positional: 2d
frame: base
