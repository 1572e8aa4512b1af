"""The policy (pure torch; no file access): observation encoders, a task embedding and a flow-matching
action expert. ``configuration`` holds every knob, ``encoders`` and ``expert`` the parts, ``modeling``
the policy that composes them."""

from dexbev.policy.configuration import PolicyConfig
from dexbev.policy.modeling import FlowPolicy

__all__ = ["FlowPolicy", "PolicyConfig"]
