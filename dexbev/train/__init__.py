"""Train a ``FlowPolicy`` on BEV caches: the library behind the ``training_run`` assets.

    python -m dexbev.train demo                     # conf/experiment/demo.yaml, caches under outputs/store
    torchrun --standalone --nproc-per-node 2 -m dexbev.train demo    # data-parallel (DDP), one process per GPU/core

Under ``torchrun`` (``WORLD_SIZE`` > 1) each process trains on its shard of every epoch and takes its share of
every step's ``train.batch_size`` (the batch is the step's, over all processes, so ``train.nproc_per_node`` changes
where a run's steps are computed, not its schedule or key), gradients are averaged by DDP (gloo on CPU, NCCL on
GPUs), and rank 0 writes the outputs. Both families train so; ``python -m dexbev.train`` and the ``training_run``
asset start ``torchrun`` themselves when ``train.nproc_per_node`` > 1.

Writes ``<out>/checkpoint.pt`` (a plain dict of tensors and config, loadable with
``torch.load(..., weights_only=True)``), ``losses.json`` and ``loss_curve.png``, and logs the loss, the
learning rate and a few (augmented) BEV inputs to wandb (offline unless ``WANDB_MODE`` says otherwise).

Every ``train.checkpoint_every`` steps it writes ``<out>/resume.pt`` (weights, EMA, optimiser, step, losses, random
states; also ``weights_only``-loadable). A rerun with the same model, training settings and caches continues from
it: the weights, EMA, optimiser and LR schedule exactly, the data order from a fresh shuffle seeded by the saved
step. ``--stop-at 10:45`` (a session's end) stops the run at its first resume state after that time and exits 75;
the same command without it goes on from there. ``train.init_checkpoint`` starts from a checkpoint of ``train``
instead of from scratch (fine-tuning): its policy config and normalisation are kept, and the new checkpoint's
lineage names it (path, sha256, and the caches it was trained on). ``train.max_minutes`` is a CPU time budget: after
timing the first ``TIMING_STEPS`` steps, a run that would overrun it shortens its schedule (the cosine decay then
ends at the budget; the checkpoint records the steps done and ``planned_steps``), and it stops at the budget in any
case.

``train_experiment`` trains by the family the model names (``dexbev.policies``): the flow policy's run is
``dexbev.policies.flow.training``; an experiment with ``model=lerobot_act`` or ``model=lerobot_diffusion`` trains
LeRobot's own policy on the aligned stores (``dexbev.policies.lerobot.training``).
"""

from __future__ import annotations

from dexbev.train.cli import train_distributed
from dexbev.train.experiment import restore_run, train_experiment

__all__ = ["restore_run", "train_distributed", "train_experiment"]
