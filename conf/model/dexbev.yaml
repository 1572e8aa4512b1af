# The Dex-BEV policy (paper §3.3, Fig. 2b): camera-view tokens and BEV tokens, each with 3D positional
# embeddings (vertex maps where the view has depth, vertex spectra where it has none), an instruction-word
# language token and a proprioception token, fused by a transformer; the flow-matching action expert.
# Proprioception and actions in the shared BEV frame. Sized for a CPU (dexbev/policies/flow/configuration.py).
family: flow
encoder: dexbev
views: true
bev: true
positional: 3d
frame: bev
channels: [16, 32, 64]
patch: 16                  # 128² views -> 8x8 tokens each
bev_patch: 16              # 224² BEV -> 14x14 tokens
# The BEV: the robot's own pixels left out (the cache's robot masks), every cell no camera saw filled as the ground,
# and the robot drawn in from its forward kinematics under what the cameras saw (dexbev/policies/flow/bev_input.py),
# so the BEV is the same under every camera and every wrist mount (run 9's probe_dexbev_drawn: 11 / 15 -> 21 / 20 of
# 30 tuning episodes under camera+layout+mount; the default since issue 38). No extra channels: the robot layer as
# channels cost 8-11 of 30 tuning episodes, and `observed` would still show each camera's shadow.
bev_layers: []
draw_robot: under
bev_fill: ground
# Each camera's tokens are left out of the fusion for a quarter of the training samples (one camera always kept),
# so the view branch cannot lean on one view's appearance (a moved camera or wrist mount).
view_dropout: 0.25
width: 128
heads: 4
layers: 2
# 16 latent tokens read the ~400 view and BEV tokens by cross-attention, then self-attention among them:
# 3.5x faster per training step on one core than self-attention over all tokens (docs/policy.md).
fusion_latents: 16
spectrum_depths: 16
spectrum_range: [0.2, 2.5]
flow_steps: 10
