# Training of the demo policy (`make demo`): a short fine-tune of the committed privileged-state
# checkpoint (checkpoints/README.md) on the demo's own demos.
init_checkpoint: checkpoints/run6/result_state.pt   # relative to the project root; its config and normalisation are kept
steps: 200
batch_size: 64
lr: 1.0e-4
weight_decay: 1.0e-4
warmup_steps: 20           # linear warmup, then cosine decay to 0
ema_decay: 0.99            # the checkpoint holds the exponential moving average of the weights
workers: 0
seed: 0
nproc_per_node: 1
