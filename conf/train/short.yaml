# A short CPU training run: enough for the loss to fall, not for a good policy.
steps: 300
batch_size: 32
lr: 3.0e-4
weight_decay: 1.0e-4
workers: 0          # DataLoader worker processes (0: in the training process)
seed: 0
nproc_per_node: 1   # > 1: the training_run asset runs `torchrun --nproc-per-node N -m dexbev.train` (DDP)
