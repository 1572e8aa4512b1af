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
  # The frame follows the table (dexbev/align/table.py): the RoI's bottom centre moved onto the table plane the
  # third-person camera sees in each episode, so the layout's table height and tilt (up to 10 cm and 5°,
  # docs/benchmark.md) leave the frame and the table top is z = 0 in every episode. In the world's frame it lay
  # anywhere between -13 and +13 cm and the drawn Dex-BEV kept 0.84 / 0.74 of its success under the layout
  # (docs/results/2026-12-24_layout-parts.md).
  frame: table
  table_camera: agentview
  z_min: -0.05
