# Training of the privileged-state baseline: a small MLP, so many fast steps.
steps: 6000
batch_size: 128
lr: 1.0e-3
warmup_steps: 300          # linear warmup, then cosine decay to 0
ema_decay: 0.999           # the checkpoint holds the exponential moving average of the weights
weight_decay: 1.0e-4
workers: 0
seed: 0
nproc_per_node: 1
