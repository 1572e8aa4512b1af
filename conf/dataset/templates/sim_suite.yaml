# @package _global_
# The suite's training data: 100 demos of one task on one robot under camera+layout+mount (the wrist camera's mount
# is drawn after the camera and the layout, so each seed keeps its camera+layout scene and trajectory). A dataset
# names its robot and `source.task`.
defaults:
  - /dataset/templates/sim
  - _self_

automation: on_demand      # 100 demos, an hour or more of CPU: built when asked (a partition added in the UI or the queue)
source:
  condition: camera+layout+mount
  n_episodes: 100
bev:
  # Fitted to the table top (benchmarks/bev_quality.py, docs/policy.md): 0.6 m covers the objects under every layout
  # mutation, 128 cells make 4.7 mm cells (a 5 cm cube ~9 px wide), and a one-cell fill closes the gaps between a
  # 128² camera's samples.
  extent: 0.6
  resolution: 128
  fill: 1
  # The layout moves the table by up to 10 cm and 5° (docs/benchmark.md) while this frame stays with the world, so the
  # table top lies between -13 and +13 cm here; a floor above that leaves the table off the raster.
  z_min: -0.15
