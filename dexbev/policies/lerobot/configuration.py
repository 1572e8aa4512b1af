"""LeRobot's own ACT and Diffusion Policy (the installed ``lerobot``) as baselines: their configs from ours, their
processors, and their checkpoints in our one-file format.

A baseline's model config (``conf/model/lerobot_act.yaml``, ``lerobot_diffusion.yaml``) names the LeRobot policy
(``type``), the cameras it reads, the image size its dataset is exported at, and ``policy``: the LeRobot config
fields that differ from LeRobot's defaults, each with its reason in the YAML. Everything else is LeRobot's: the
model, the loss, the normalisation (its pre/post-processor pipelines on the dataset's statistics), the optimiser
and scheduler presets, and ``select_action``'s queues at inference.

A checkpoint is a plain dict, ``torch.load(..., weights_only=True)``-safe like the flow policy's: ``lerobot``
holds the policy config (draccus-encoded JSON), the weights and the normalisation statistics; the rest is the run's
record. ``<out>/pretrained_model/`` beside it is the same policy in LeRobot's own format, for LeRobot users.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

#: Our model types -> LeRobot's policy types.
BASELINES = {"lerobot_act": "act", "lerobot_diffusion": "diffusion"}
#: The LeRobot dataset keys a baseline reads (besides its cameras' ``observation.images.<camera>``).
STATE_KEY, TASK_KEY, ACTION_KEY = "observation.state", "observation.environment_state", "action"


def image_key(camera: str) -> str:
    return f"observation.images.{camera}"


def baseline_config(model_cfg: dict, features: dict[str, dict]):
    """The LeRobot policy config for our ``model_cfg`` on a LeRobot dataset with ``features`` (its
    ``meta.features``): the state, the model's cameras and (multi-task datasets) the task one-hot in, the
    dataset's ``action`` out. Nothing is downloaded: a config that names pretrained weights is refused."""
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.factory import make_policy_config

    kind = BASELINES.get(str(model_cfg.get("type")))
    if kind is None:
        raise ValueError(f"model.type {model_cfg.get('type')!r} is not a LeRobot baseline; known: {sorted(BASELINES)}")
    overrides = dict(model_cfg.get("policy") or {})
    if overrides.get("pretrained_backbone_weights", None) is not None:
        raise ValueError("model.policy.pretrained_backbone_weights must be null: baselines train from scratch")
    overrides["pretrained_backbone_weights"] = None
    for key in ("down_dims", "crop_shape", "resize_shape", "optimizer_betas"):
        if overrides.get(key) is not None:
            overrides[key] = tuple(overrides[key])
    missing = [k for k in [STATE_KEY, ACTION_KEY, *map(image_key, model_cfg["cameras"])] if k not in features]
    if missing:
        raise ValueError(f"the LeRobot dataset has no {missing}; it has {sorted(features)}")

    def feature(key: str, kind: FeatureType) -> PolicyFeature:
        shape = tuple(features[key]["shape"])
        if kind is FeatureType.VISUAL:  # (h, w, c) in the dataset, (c, h, w) for the policy
            shape = (shape[2], shape[0], shape[1])
        return PolicyFeature(type=kind, shape=shape)

    inputs = {STATE_KEY: feature(STATE_KEY, FeatureType.STATE)}
    inputs.update({image_key(c): feature(image_key(c), FeatureType.VISUAL) for c in model_cfg["cameras"]})
    if TASK_KEY in features:
        inputs[TASK_KEY] = feature(TASK_KEY, FeatureType.ENV)
    return make_policy_config(
        kind,
        input_features=inputs,
        output_features={ACTION_KEY: feature(ACTION_KEY, FeatureType.ACTION)},
        device="cpu",
        push_to_hub=False,
        **overrides,
    )


def used_statistics(config, stats: dict) -> dict[str, dict[str, torch.Tensor]]:
    """The dataset statistics of the features the policy reads or writes, as float32 tensors."""
    keys = [*config.input_features, *config.output_features]
    return {k: {s: torch.as_tensor(v, dtype=torch.float32) for s, v in stats[k].items()} for k in keys}


def make_processors(config, stats: dict):
    """LeRobot's own pre/post-processor pipelines for the policy, on the dataset's statistics."""
    from lerobot.policies.factory import make_pre_post_processors

    return make_pre_post_processors(config, dataset_stats=stats)


def make_baseline(config):
    """A freshly initialised LeRobot policy for ``config``."""
    from lerobot.policies.factory import get_policy_class

    return get_policy_class(config.type)(config=config)


def baseline_state(config, policy, stats: dict) -> dict:
    """The ``lerobot`` entry of a checkpoint. Its weights are float16, half the size (still 38 and 59 MB for ACT and
    Diffusion Policy, which the result queue commits); ``load_state_dict`` casts them back into the
    float32 policy, so a checkpoint evaluated anywhere is the one evaluated where it was trained."""
    import draccus

    return {
        "type": config.type,
        "config": json.dumps(draccus.encode(config)),
        "state_dict": {
            k: v.detach().half() if v.is_floating_point() else v.detach().clone()
            for k, v in policy.state_dict().items()
        },
        "stats": used_statistics(config, stats),
    }


def save_pretrained(out: Path, config, policy, stats: dict) -> Path:
    """The policy and its processors in LeRobot's own format (``from_pretrained`` loads them)."""
    pre, post = make_processors(config, used_statistics(config, stats))
    policy.save_pretrained(out)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return out


def load_baseline(state: dict):
    """(policy in eval mode, pre-processor, post-processor) from a checkpoint's ``lerobot`` entry."""
    import draccus
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies import factory  # noqa: F401  (registers the policies' config classes with draccus)

    config = draccus.decode(PreTrainedConfig, json.loads(state["config"]))
    policy = make_baseline(config)
    policy.load_state_dict(state["state_dict"])
    pre, post = make_processors(config, state["stats"])
    return policy.eval(), pre, post
