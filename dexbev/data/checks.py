"""Dataset configs composed and checked: a config's values are checked before any stage reads data with them.

A wrong value (``cache.chunk_steps: 0``, ``depth_scale: abc``, a 2-element ``rotation_deg``) is an
error that names the config and the key, instead of a ``cv2.error`` or silently wrong data later.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from dexbev.config import conf_dir, load_named_config
from dexbev.data.sources.mapping import check_camera_mapping
from dexbev.data.stages import ALIGNED_KEYS, RAW_KEYS, SOURCE_EXECUTION_KEYS, aligned_bev, stores_config
from dexbev.names import check_name
from dexbev.protocol import check_condition
from dexbev.robots import robot_from_config

#: Keys of ``cameras.<name>`` in a dataset config.
CAMERA_KEYS = {"calibration", "convention", "depth_scale", "mount", "extrinsic_override", "icp"}


class ConfigError(ValueError):
    """A dataset config value breaks a rule; the message names the config and the key."""


def _number(where: str, key: str, value, *, positive=False, minimum=None, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: {key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: {key} must be finite, got {value!r}")
    if integer and int(value) != value:
        raise ConfigError(f"{where}: {key} must be a whole number, got {value!r}")
    if positive and value <= 0:
        raise ConfigError(f"{where}: {key} must be > 0, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"{where}: {key} must be >= {minimum}, got {value!r}")
    return value


def _vector(where: str, key: str, value, n: int, **rules) -> list:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(f"{where}: {key} must be a list of {n} numbers, got {value!r}")
    return [_number(where, f"{key}[{i}]", v, **rules) for i, v in enumerate(value)]


def check_dataset_config(cfg: DictConfig, where: str | None = None) -> DictConfig:
    """Raise ``ConfigError`` on the first value that breaks a rule; return ``cfg`` unchanged."""
    where = where or f"dataset config '{cfg.get('name')}' (conf/dataset/{cfg.get('name')}.yaml)"
    data = OmegaConf.to_container(cfg, resolve=True)
    _check_path_names(where, data)
    cache = data.get("cache") or {}
    if cache:
        _number(where, "cache.chunk_steps", cache.get("chunk_steps"), minimum=1, integer=True)
        _number(where, "cache.chunk_spacing_s", cache.get("chunk_spacing_s"), positive=True)
        if cache.get("sample_spacing_s") is not None:
            _number(where, "cache.sample_spacing_s", cache["sample_spacing_s"], positive=True)
        _vector(where, "cache.view_size", cache.get("view_size"), 2, minimum=1, integer=True)
        _number(where, "cache.workers", cache.get("workers", 1), minimum=0, integer=True)
    bev = data.get("bev") or {}
    if bev:
        _number(where, "bev.extent", bev.get("extent"), positive=True)
        _number(where, "bev.resolution", bev.get("resolution"), minimum=1, integer=True)
        if _number(where, "bev.fill", bev.get("fill", 0), minimum=0, integer=True) > 8:
            raise ConfigError(f"{where}: bev.fill is a hole-filling radius in cells, at most 8, got {bev['fill']}")
        lo, hi = _number(where, "bev.z_min", bev.get("z_min")), _number(where, "bev.z_max", bev.get("z_max"))
        if lo >= hi:
            raise ConfigError(f"{where}: bev.z_min ({lo}) must be below bev.z_max ({hi})")
        if not isinstance(bev.get("robot_layer", False), bool):
            raise ConfigError(f"{where}: bev.robot_layer must be true or false, got {bev['robot_layer']!r}")
        _number(where, "bev.robot_mask_margin_px", bev.get("robot_mask_margin_px", 1), minimum=0, integer=True)
        frame = bev.get("frame", "roi_bottom_center")
        if frame not in ("robot_base", "roi_bottom_center", "table"):
            raise ConfigError(f"{where}: bev.frame must be robot_base, roi_bottom_center or table, got {frame!r}")
        if frame == "table" and (not isinstance(bev.get("roi"), dict) or not bev.get("table_camera")):
            raise ConfigError(
                f"{where}: bev.frame table moves a configured bev.roi onto the table that bev.table_camera sees: "
                "give both"
            )
    temporal = data.get("temporal") or {}
    if temporal:
        _number(where, "temporal.v_std", temporal.get("v_std"), positive=True)
        _number(where, "temporal.omega_std", temporal.get("omega_std"), positive=True)
        _number(where, "temporal.eps", temporal.get("eps"), minimum=0)
        if temporal.get("static", "keep") not in ("keep", "drop"):
            raise ConfigError(f"{where}: temporal.static must be keep or drop, got {temporal['static']!r}")
    depth = ((data.get("alignment") or {}).get("depth")) or {}
    if depth.get("plausible_m") is not None:
        lo, hi = _vector(where, "alignment.depth.plausible_m", depth["plausible_m"], 2, positive=True)
        if lo >= hi:
            raise ConfigError(
                f"{where}: alignment.depth.plausible_m must be [low, high] with low < high, got {[lo, hi]}"
            )
    tcp = ((data.get("alignment") or {}).get("tcp")) or {}
    if tcp.get("max_offset_m") is not None:
        _number(where, "alignment.tcp.max_offset_m", tcp["max_offset_m"], positive=True)
    for cam, settings in (data.get("cameras") or {}).items():
        _check_camera(where, cam, settings or {})
    return cfg


def _check_path_names(where: str, data: dict) -> None:
    """Every name of the config that becomes part of a path (``dexbev.names.check_name``), named by its key."""

    def name(value, kind: str, key: str) -> None:
        check_name(value, kind, f"{where}: {key}")

    name(data.get("name"), "dataset", "name")
    name((data.get("robot") or {}).get("name"), "robot", "robot.name")
    source = data.get("source") or {}
    if source.get("demos_of") is not None:
        name(source["demos_of"], "dataset", "source.demos_of")
    if source.get("type") == "sim":  # a benchmark task and condition (for MCAP, `task` is the instruction's text)
        name(source.get("task"), "task", "source.task")
        try:
            check_condition(source.get("condition", "official"))
        except ValueError as err:
            raise ConfigError(f"{where}: source.condition: {err}") from None
    check_camera_mapping(source.get("cameras") or {}, where, lerobot=source.get("type") == "lerobot")
    for cam in data.get("cameras") or {}:
        name(cam, "camera", "cameras")
    for i, cam in enumerate((data.get("bev") or {}).get("cameras") or []):
        name(cam, "camera", f"bev.cameras[{i}]")


def _check_camera(where: str, cam: str, settings: dict) -> None:
    prefix = f"cameras.{cam}"
    if not isinstance(settings, dict):
        raise ConfigError(f"{where}: {prefix} must be a mapping of settings, got {settings!r}")
    unknown = sorted(set(settings) - CAMERA_KEYS)
    if unknown:
        raise ConfigError(f"{where}: {prefix} has unknown keys {unknown} (known: {sorted(CAMERA_KEYS)})")
    if "depth_scale" in settings:
        _number(where, f"{prefix}.depth_scale", settings["depth_scale"], positive=True)
    override = settings.get("extrinsic_override")
    if override:
        if not isinstance(override, dict):
            raise ConfigError(f"{where}: {prefix}.extrinsic_override must be a mapping, got {override!r}")
        unknown = sorted(set(override) - {"T_world_cam", "translation", "rotation_deg"})
        if unknown:
            raise ConfigError(
                f"{where}: {prefix}.extrinsic_override has unknown keys {unknown} "
                "(known: T_world_cam, or translation + rotation_deg)"
            )
        if override.get("T_world_cam") is not None:
            T = override["T_world_cam"]
            if not isinstance(T, (list, tuple)) or len(T) != 4:
                raise ConfigError(f"{where}: {prefix}.extrinsic_override.T_world_cam must be a 4x4 matrix, got {T!r}")
            for i, row in enumerate(T):
                _vector(where, f"{prefix}.extrinsic_override.T_world_cam[{i}]", row, 4)
        for key in ("translation", "rotation_deg"):
            if override.get(key) is not None:
                _vector(where, f"{prefix}.extrinsic_override.{key}", override[key], 3)


def check_bev_cameras(cfg: DictConfig, cameras: dict) -> tuple[str, ...] | None:
    """``bev.cameras`` (the RGB-D cameras the BEV is built from; None: all), checked against the store's ``cameras``."""
    wanted = cfg.bev.get("cameras")
    if wanted is None:
        return None
    depth = [k for k, v in cameras.items() if v["depth"]]
    unknown = sorted(set(wanted) - set(depth))
    if unknown:
        raise ValueError(f"{cfg.name}: bev.cameras names {unknown}, which are not RGB-D cameras here: {depth}")
    return tuple(str(c) for c in wanted)


def load_dataset_config(name: str, overrides: Sequence[str] = (), conf: Path | None = None) -> DictConfig:
    """Compose ``conf/dataset/<name>.yaml`` (with its robot, BEV, temporal, alignment and cache groups), its
    values checked (``check_dataset_config``)."""
    where = f"{Path(conf or conf_dir()) / 'dataset' / f'{name}.yaml'}"
    cfg = check_dataset_config(load_named_config("dataset", name, overrides, conf), where)
    robot = cfg.get("robot") or {}
    robot_file = Path(conf or conf_dir()) / "robot" / f"{robot.get('name')}.yaml"
    robot_from_config(robot, f"{robot_file} (the robot of {where})")
    owner = (cfg.get("source") or {}).get("demos_of")
    if owner:
        check_shared_stores(cfg, load_dataset_config(str(owner), overrides, conf), where)
    return cfg


def check_shared_stores(cfg: DictConfig, owner: DictConfig, where: str) -> None:
    """A dataset reading another's raw and aligned stores (``source.demos_of``) must agree with it on every
    setting those two stages read; only its BEV cache is its own (``dexbev.data.stages.stores_config``)."""
    if owner.source.get("demos_of"):
        raise ConfigError(
            f"{where}: source.demos_of names {owner.name}, which reads {owner.source.demos_of}'s stores itself; "
            f"name {owner.source.demos_of}"
        )

    def read_by_the_stores(c: DictConfig) -> dict:
        data = OmegaConf.to_container(c, resolve=True)
        data["source"] = {k: v for k, v in data["source"].items() if k not in SOURCE_EXECUTION_KEYS}
        out = {k: data.get(k) for k in (*RAW_KEYS, *ALIGNED_KEYS) if k != "name"}
        out["bev (frame and RoI)"] = aligned_bev(c)
        out["cache (chunk settings)"] = [data["cache"]["chunk_steps"], data["cache"]["chunk_spacing_s"]]
        return out

    mine, theirs = read_by_the_stores(stores_config(cfg)), read_by_the_stores(owner)
    differ = [k for k in mine if mine[k] != theirs[k]]
    if differ:
        raise ConfigError(
            f"{where}: source.demos_of reads {owner.name}'s raw and aligned stores, so its {', '.join(differ)} "
            f"must be {owner.name}'s; only what the BEV cache reads (cache, bev) may differ"
        )
