# @package _global_
# A Lift result row: The Dex-BEV policy: camera-view tokens and BEV tokens with 3D positional embeddings, proprio and
# actions in the BEV frame.
# Trained on 100 camera+layout demos per robot (Panda, UR5e), evaluated under the four conditions.
#   .venv/bin/python -m workflows.demo --experiment result_dexbev --storage outputs/result
defaults:
  - /model@model: dexbev
  - /train@train: result
  - /eval@eval: result
  - _self_

name: result_dexbev
datasets: [sim_lift_panda_100, sim_lift_ur5e_100]
automation: on_demand                        # an hour of CPU: trained when asked, not on every data change
model:
  bev_patch: 8                               # 128² BEV over 0.6 m -> 16x16 tokens of 3.75 cm
  # The latents read the view tokens and the BEV tokens by one cross-attention each, so the 256 BEV tokens do not
  # dilute the 128 view tokens' softmax.
  fusion_per_branch: true
  # The third-person camera reaches the policy through the BEV alone, which a moved camera does not change; only
  # the wrist camera, which rides on the hand, becomes view tokens, embedded in the TCP frame as well as the BEV
  # frame, and the BEV tokens are embedded in the TCP frame too (third-person view tokens break under a moved
  # camera: docs/results/).
  cameras: [robot0_eye_in_hand]
  tcp_embedding: true
  bev_tcp_embedding: true
