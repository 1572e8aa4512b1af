# A short CPU training run: enough for the loss to fall, not for a good policy.
steps: 300
batch_size: 32
lr: 3.0e-4
weight_decay: 1.0e-4
warmup_steps: 30     # linear warmup, then cosine decay to 0
ema_decay: 0.99      # the checkpoint holds the exponential moving average of the weights
workers: 0          # DataLoader worker processes (0: in the training process)
seed: 0
nproc_per_node: 1   # > 1: the training_run asset runs `torchrun --nproc-per-node N -m dexbev.train` (DDP)
