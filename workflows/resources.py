"""Resources chosen per environment, in one mapping (`resources_for`); the resource classes live beside the
assets that use them (`assets/resources.py`)."""

from __future__ import annotations

import os
from pathlib import Path

from assets.resources import Hydra, Sharding, Storage, Wandb


def resources_for(environment: str | None = None) -> dict:
    """The resources of an environment: `local` (default; what `make demo` runs with) or `smoke` (the smallest run).
    `results` (the DuckDB file) is derived from `storage` by `build_definitions`."""
    environment = environment or os.environ.get("DEXBEV_ENV", "local")
    storage = os.environ.get("DEXBEV_STORAGE", "outputs/store")
    # DEXBEV_SHARD_EPISODES: episodes per step of the sharded data stages (more workers: smaller steps).
    sharding = Sharding(episodes=int(os.environ.get("DEXBEV_SHARD_EPISODES", "25")))
    common = {"storage": Storage(root=storage), "wandb": Wandb(dir=str(Path(storage) / "wandb")), "sharding": sharding}
    environments = {
        "local": {**common, "hydra": Hydra()},
        # The smallest end-to-end run (the slow e2e test): 2 demos per dataset, 20 steps, 1 episode per cell.
        "smoke": {
            **common,
            "hydra": Hydra(
                dataset_overrides=["source.n_episodes=2"], experiment_overrides=["train.steps=20", "eval.episodes=1"]
            ),
        },
    }
    if environment not in environments:
        raise ValueError(f"DEXBEV_ENV must be one of {sorted(environments)}, got {environment!r}")
    return environments[environment]
