"""The Dex-BEV policy: a 2D convolutional backbone over the BEV image with 3D positional embeddings
from its vertex map, and a flow-matching action expert (pure torch; no file access)."""

from dexbev.policy.configuration import PolicyConfig
from dexbev.policy.modeling import BevFlowPolicy

__all__ = ["BevFlowPolicy", "PolicyConfig"]
