# Training of the Lift result models (conf/experiment/result_*.yaml) on one CPU core, one budget for all of them
# (issue 38): 9000 steps of batch 32 (about 18 passes over the 2 x 100 demos' 15,454 frames), fixed as steps so
# every machine runs the same schedule; about 30 CPU-min for result_ablation_2d, 40 for result_dexbev_bev and 60 for
# the drawn result_dexbev on this project's one core. The models trained before issue 38 keep their recipe in
# result_6000_steps.yaml.
steps: 9000
batch_size: 32
lr: 1.0e-3                 # at 3e-4 every vision model's loss was still falling at step 6000
weight_decay: 1.0e-4
warmup_steps: 300          # linear warmup, then cosine decay to 0
ema_decay: 0.999           # the checkpoint holds the exponential moving average of the weights
augment:
  # The layout's SE(2) range (issue 37, screened on tuning seeds with result_dexbev_bev): the whole scene moved in the
  # BEV plane by whole cells, up to 10 cm, and turned by up to 10 degrees, with proprio, actions and poses.
  bev_shift_m: 0.10
  bev_rotate_deg: 10
  view_shift_px: 4         # camera images shifted (edge-padded), their vertex maps and principal points with them
  # BEV cells hidden as no camera saw them (dexbev/policies/flow/occlusion.py), e.g. {shadow_p: 0.5, crop_p: 0.25,
  # occluder_p: 0.25}: off, since model.bev_fill fills them as the ground anyway.
  occlusion: null
max_minutes: null          # no time cap: the budget is the steps
checkpoint_every: 500      # steps between resume states (<out>/resume.pt)
log_images_every: 1000     # steps between BEV inputs logged to wandb
workers: 0
seed: 0
nproc_per_node: 1
