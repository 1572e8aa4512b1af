"""The LeRobot family: LeRobot's own ACT and Diffusion Policy (the installed ``lerobot``) as baselines
(``conf/model/lerobot_act.yaml``, ``lerobot_diffusion.yaml``).

``configuration`` makes their LeRobot configs from ours and holds their checkpoint entry, ``training`` trains them
the way ``lerobot-train`` does on our demos exported as a LeRobot dataset, and ``controller`` drives them in the
benchmark. A LeRobot checkpoint is served by LeRobot itself (``<run>/pretrained_model/``), not by ``dexbev.serve``.
"""

from __future__ import annotations


class LeRobotFamily:
    """``PolicyFamily`` for LeRobot's policies (``dexbev.policies``)."""

    name = "lerobot"

    def train(self, exp, datasets, out_dir, progress=True, wandb_run=None) -> dict:
        from dexbev.policies.lerobot.training import train_baseline

        aligned = [d.aligned for d in datasets]
        return train_baseline(exp, aligned, datasets[0].storage, out_dir, progress, wandb_run)

    def controller(self, state, env, settings):
        from dexbev.policies.lerobot.controller import LeRobotController

        return LeRobotController.from_checkpoint(state, env.robot, settings.bev)

    def load(self, state):
        from dexbev.policies.lerobot.configuration import load_baseline

        policy, _, _ = load_baseline(state["lerobot"])
        return policy

    def deploy(self, checkpoint, robot, **options):
        raise ValueError(
            f"{checkpoint}: a LeRobot checkpoint; serve it with LeRobot from its run's pretrained_model/ folder"
        )

    def check_restore(self, state, exp) -> None:
        trained = list(state.get("cameras") or [])
        if exp.model.get("cameras") is not None and trained != list(exp.model.cameras):
            raise ValueError(
                f"experiment {exp.name!r}: the committed checkpoint was trained on cameras {trained}, "
                f"the experiment's model reads {list(exp.model.cameras)}"
            )

    def recognises(self, state) -> bool:
        return "lerobot" in state  # checkpoints written before they recorded their family


FAMILY = LeRobotFamily()

__all__ = ["FAMILY", "LeRobotFamily"]
