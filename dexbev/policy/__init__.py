"""The policy: observation encoders, a task embedding and a flow-matching action expert. ``configuration`` holds
every knob, ``encoders`` and ``expert`` the parts, ``modeling`` the policy that composes them; ``observation`` turns
a raw observation into its inputs, and ``load`` (``deployed``) puts a checkpoint on a robot."""

from dexbev.policy.configuration import PolicyConfig
from dexbev.policy.modeling import FlowPolicy


def load(checkpoint, robot: str, T_world_bev=None, seed: int = 0, noise_scale: float = 0.5):
    """A checkpoint on ``robot``, in the deployment's BEV frame: a ``DeployedPolicy`` with ``act(observation)``
    (``dexbev.policy.deployed``; docs/deploy.md)."""
    from dexbev.policy.deployed import DeployedPolicy

    return DeployedPolicy(checkpoint, robot, T_world_bev, seed, noise_scale)


__all__ = ["FlowPolicy", "PolicyConfig", "load"]
