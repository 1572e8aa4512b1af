# Dex-BEV with the BEV branch only: BEV tokens with their 3D positional embedding, language and proprio tokens.
defaults:
  - dexbev
  - _self_
views: false
# With no view tokens nothing else shows the gripper: the robot is drawn into the BEV from its model (the cache's
# robot layer), under what the cameras saw, so it never hides the cube (run 8, docs/results.md: 21/30 and 15/30 on
# the Panda's and the UR5e's tuning seeds; without it 19/30 on the Panda and 3/50 on the UR5e's seeds 1000+; drawn
# over the cube 11/30 on the Panda).
draw_robot: under
