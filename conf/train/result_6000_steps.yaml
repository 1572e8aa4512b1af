# The result models' training before issue 38 (result.yaml is today's): 6000 steps on one CPU core within 45 min of
# CPU (`max_minutes` caps the run and, if `steps` would not fit, the cosine schedule is shortened to the budget
# after timing the first steps: dexbev/policies/flow/training.py), with a 3 cm scene shift. The committed
# checkpoints trained so (official_*, layout_*_frame, the archived probes) keep it, so their configs still give their
# keys. Issue 20's suite rows were trained so too; they are a record now (checkpoints/run_issue20/).
steps: 6000               # about 0.2-0.45 s a step on one core
batch_size: 32
lr: 1.0e-3                 # at 3e-4 every vision model's loss was still falling at step 6000
weight_decay: 1.0e-4
warmup_steps: 300          # linear warmup, then cosine decay to 0
ema_decay: 0.999           # the checkpoint holds the exponential moving average of the weights
augment:
  bev_shift_m: 0.03        # the scene moved in the BEV plane by whole cells, with proprio, actions and poses
  view_shift_px: 4         # camera images shifted (edge-padded), their vertex maps and principal points with them
  # BEV cells hidden as no camera saw them (dexbev/policies/flow/occlusion.py), e.g. {shadow_p: 0.5, crop_p: 0.25,
  # occluder_p: 0.25}: off, since model.bev_fill fills them as the ground anyway.
  occlusion: null
max_minutes: 45
checkpoint_every: 500      # steps between resume states (<out>/resume.pt)
log_images_every: 1000     # steps between BEV inputs logged to wandb
workers: 0
seed: 0
nproc_per_node: 1
