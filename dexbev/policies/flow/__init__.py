"""The flow family: the paper's policy and its ablations (``conf/model/dexbev.yaml``, ``dexbev_bev``,
``ablation_2d``, ``small``, ``state``). Observation encoders with 3D positional embeddings, a task embedding and a
flow-matching action expert, trained on the BEV caches.

``configuration`` holds every knob, ``encoders`` and ``expert`` the parts, ``modeling`` the policy that composes
them; ``training`` its training run, ``observation`` turns a raw observation into its inputs, ``controller`` drives
it in the benchmark and ``deployed`` puts a checkpoint on a robot; ``checkpoint`` its entries in a checkpoint.
"""

from __future__ import annotations

from dexbev.policies.flow.configuration import PolicyConfig
from dexbev.policies.flow.modeling import FlowPolicy


class FlowFamily:
    """``PolicyFamily`` for the flow policy (``dexbev.policies``)."""

    name = "flow"

    def train(self, exp, datasets, out_dir, progress=True, wandb_run=None) -> dict:
        from dexbev.policies.flow.training import train

        return train(exp, [d.cache for d in datasets], out_dir, progress, wandb_run)

    def controller(self, state, env, settings):
        from dexbev.policies.flow.checkpoint import flow_policy
        from dexbev.policies.flow.controller import policy_controller

        return policy_controller(
            flow_policy(state),
            state["tasks"],
            settings.bev,
            env,
            float(state["chunk_spacing"]),
            settings.replan_steps,
            settings.control,
            state.get("objects", []),
            state.get("grid"),
            settings.noise_scale,
        )

    def load(self, state):
        from dexbev.policies.flow.checkpoint import flow_policy

        return flow_policy(state)

    def deploy(self, checkpoint, robot, **options):
        from dexbev.policies.flow.deployed import DeployedPolicy

        return DeployedPolicy(checkpoint, robot, **options)

    def check_restore(self, state, exp) -> None:
        if exp.model.get("cameras") is None:
            return
        trained = list(state["policy"].get("cameras") or [])
        if trained != list(exp.model.cameras):
            raise ValueError(
                f"experiment {exp.name!r}: the committed checkpoint was trained on cameras {trained}, "
                f"the experiment's model reads {list(exp.model.cameras)}"
            )

    def recognises(self, state) -> bool:
        from dexbev.policies.flow.checkpoint import is_flow_checkpoint

        return is_flow_checkpoint(state)


FAMILY = FlowFamily()

__all__ = ["FAMILY", "FlowFamily", "FlowPolicy", "PolicyConfig"]
