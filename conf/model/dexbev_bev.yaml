# Dex-BEV with the BEV branch only: BEV tokens with their 3D positional embedding, language and proprio tokens.
defaults:
  - dexbev
  - _self_
views: false
# With no view tokens only the BEV shows the gripper: dexbev.yaml's drawn robot (draw_robot: under, from the
# cache's robot layer, under what the cameras saw, so it never hides the cube: drawn over it, the Panda's tuning
# episodes fell from 21 to 11 of 30).
