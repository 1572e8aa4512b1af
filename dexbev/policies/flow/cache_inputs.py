"""The policy's side of the BEV cache: its config completed from the caches' indexes, and the cache
fields it trains on. Both read index dicts (``dexbev.data.cache.load_cache_index``), never files."""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from dexbev.data.loader import union_objects
from dexbev.policies.flow.configuration import PolicyConfig
from dexbev.policies.flow.modeling import FlowPolicy
from dexbev.policies.runs import model_identity

log = logging.getLogger(__name__)


def policy_config(exp: DictConfig, indexes: list[dict]) -> PolicyConfig:
    """The experiment's model config, completed from the caches: tasks, chunk length, object state size and,
    for the token encoder, the cameras (which have depth), the view size and the RoI of the BEV grid."""
    knobs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in model_identity(exp.model).items()}
    first = indexes[0]
    fields, grid, cameras = first["fields"], first["grid"], first["cameras"]
    for idx in indexes[1:]:
        if idx["grid"] != grid and knobs.get("encoder") in ("bev", "dexbev") and knobs.get("bev", True):
            raise ValueError(
                f"caches '{first['name']}' and '{idx['name']}' have different BEV grids ({grid} vs "
                f"{idx['grid']}); a BEV policy trains on one grid"
            )
        if idx["cameras"] != cameras and knobs.get("encoder") == "dexbev" and knobs.get("views", True):
            raise ValueError(
                f"caches '{first['name']}' and '{idx['name']}' have different cameras "
                f"({sorted(cameras)} vs {sorted(idx['cameras'])}); a view-token policy needs the same set"
            )
    chosen = knobs.pop("cameras", None) or tuple(cameras)  # model.cameras: a subset of the cache's views as tokens
    missing = [c for c in chosen if c not in cameras]
    if missing:
        raise ValueError(
            f"experiment '{exp.get('name')}': model.cameras names {missing}, which cache '{first['name']}' "
            f"does not hold (it has {sorted(cameras)})"
        )
    uses_robot = "robot" in knobs.get("bev_layers", ()) or knobs.get("draw_robot")
    if uses_robot and not all(idx["grid"].get("robot_layer") for idx in indexes):
        # Like a view without depth, a dataset without joint positions has no robot layer: the policy goes without.
        without = [idx["name"] for idx in indexes if not idx["grid"].get("robot_layer")]
        log.warning("caches %s have no robot layer (no joint positions): the policy reads the BEV without it", without)
        knobs["bev_layers"] = tuple(layer for layer in knobs.get("bev_layers", ()) if layer != "robot")
        knobs["draw_robot"] = False
    half = float(grid["extent"]) / 2
    tasks = tuple(sorted({t for idx in indexes for t in idx["tasks"]}))  # the loader's order (BevCacheDataset.tasks)
    return PolicyConfig(
        **knobs,
        n_tasks=len(tasks),
        chunk_steps=int(first["chunk"]["steps"]),
        object_dim=9 * len(union_objects(indexes)) if "object_state" in fields else 0,
        tasks=tasks,
        cameras=tuple(chosen),
        embodiments=tuple(sorted({idx["robot"] for idx in indexes})),
        depth_cameras=tuple(c for c in chosen if cameras[c]["depth"]),
        view_size=tuple(cameras[chosen[0]]["size"]) if chosen else (128, 128),
        tcp_cameras=tuple(c for c in chosen if all(idx["cameras"][c].get("on_tcp", False) for idx in indexes)),
        roi_bounds=((-half, half), (-half, half), (float(grid["z_min"]), float(grid["z_max"]))),
    )


def training_fields(model: FlowPolicy) -> tuple[list[str], bool, bool]:
    """The cache fields a policy trains on, and whether the loader builds the BEV vertex map and the embodiment id."""
    inputs = set(model.inputs)
    vertex, embodiment = "bev_vertex" in inputs, "embodiment_id" in inputs
    fields = (
        (inputs - {"bev_vertex", "embodiment_id"})
        | {"actions", "arm_mask", "task_id", "proprio"}
        | ({"bev_height"} if vertex else set())
    )
    return sorted(fields), vertex, embodiment
