"""Stage identity: which config sections each data stage reads, and the hashes that chain them.

A dataset goes ``raw -> aligned -> BEV cache``. Each stage's hash covers the config sections it reads
and its upstream stage's hash, so an edit recomputes exactly the stages that read what changed. The
raw stage also covers the fingerprint of the source's files (``dexbev.data.fingerprint``), and the
cache's hash is the dataset's identity as the graph sees it (``dataset_version``). This module sits
below every stage, so the stages and the graph read one definition.
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from dexbev.config import config_hash
from dexbev.data.fingerprint import fingerprint_digest
from dexbev.paths import DatasetPaths

#: The parts of a dataset config the raw stage depends on.
RAW_KEYS = ("name", "source", "robot", "cameras")
#: Source settings that change how the raw stage runs, not what it writes (left out of its hash).
SOURCE_EXECUTION_KEYS = ("workers", "reader")
#: The parts of a dataset config the aligned stage depends on (plus the raw store's hash and ``aligned_bev``).
ALIGNED_KEYS = ("robot", "alignment", "temporal", "cameras")
#: Bumped whenever what a cache shard holds changes (2: T_bev_base, object_state; 3: the robot layer; 4: robot masks
#: that keep the scene seen past the model's silhouette; 5: the robot's surface decimated, not vertex-clustered;
#: 6: images and maps encoded row by row, vertex maps stored as depth: dexbev.data.cache_rows), so old caches are
#: rebuilt.
CACHE_FORMAT = "dexbev-bev-cache/7"
#: The parts of a dataset config the BEV cache depends on (plus the aligned store's hash).
CACHE_KEYS = ("cache", "bev")
#: Cache settings that change how a cache is built, not what it holds.
CACHE_EXECUTION_KEYS = ("workers",)


def stores_config(cfg: DictConfig) -> DictConfig:
    """The config a dataset's raw and aligned stores are built from: its own, or, where ``source.demos_of`` names
    another dataset, that dataset's (its name, no ``demos_of``). Such a dataset shares those stores and builds only
    its own BEV cache: the same demos with a BEV from fewer cameras, say. ``load_dataset_config`` checks that the
    two configs agree on everything the shared stages read."""
    owner = (cfg.get("source") or {}).get("demos_of")
    if not owner:
        return cfg
    data = OmegaConf.to_container(cfg, resolve=True)
    data["name"] = str(owner)
    del data["source"]["demos_of"]
    return OmegaConf.create(data)


def dataset_paths(storage, cfg: DictConfig) -> DatasetPaths:
    """Where a dataset's stages live: its raw and aligned stores are its ``stores_config``'s."""
    return DatasetPaths(storage, str(cfg.name), str(stores_config(cfg).name))


def stage_hash(cfg: DictConfig, keys, *upstream: str) -> str:
    """The hash of the config sections a stage reads (and of its upstream stage's hash)."""
    data = OmegaConf.to_container(cfg, resolve=True)
    if isinstance(data.get("source"), dict):
        data["source"] = {k: v for k, v in data["source"].items() if k not in SOURCE_EXECUTION_KEYS}
    return config_hash({k: data.get(k) for k in keys}, *upstream)


def raw_hash(cfg: DictConfig, fingerprint: dict | None = None) -> str:
    """The raw stage's identity: the config sections it reads and the fingerprint of the source's files
    (``fingerprint``, when the caller has read it already)."""
    return stage_hash(cfg, RAW_KEYS, fingerprint_digest(cfg, fingerprint))


def aligned_bev(cfg: DictConfig) -> dict:
    """The BEV settings the aligned stage reads: the frame and the RoI, and the BEV volume only where it
    crops ICP (no RoI). The raster's resolution and hole filling belong to the BEV cache alone, so
    changing them rebuilds the cache but not this stage."""
    bev = OmegaConf.to_container(cfg.bev, resolve=True)
    used = {"frame": bev.get("frame"), "roi": bev.get("roi")}
    if bev.get("frame") == "table":  # the camera whose view of the table places each episode's frame
        used["table_camera"] = bev.get("table_camera")
    if bev.get("roi") is None:
        used.update({k: bev.get(k) for k in ("extent", "z_min", "z_max")})
    return used


def aligned_hash(cfg: DictConfig, raw: str) -> str:
    """The aligned stage's identity, on top of the raw stage's hash ``raw``."""
    # The chunk settings enter through the chunk statistics recorded here; the rest of `cache` does not.
    chunk = f"chunk={int(cfg.cache.chunk_steps)}x{float(cfg.cache.chunk_spacing_s)}"
    return stage_hash(cfg, ALIGNED_KEYS, raw, chunk, config_hash(aligned_bev(cfg)))


def cache_hash(cfg: DictConfig, aligned: str) -> str:
    """The BEV cache's identity, on top of the aligned stage's hash ``aligned``."""
    content = {
        k: v for k, v in OmegaConf.to_container(cfg.cache, resolve=True).items() if k not in CACHE_EXECUTION_KEYS
    }
    return config_hash(
        {"cache": content, "bev": OmegaConf.to_container(cfg.bev, resolve=True), "format": CACHE_FORMAT}, aligned
    )


def dataset_version(cfg: DictConfig, fingerprint: dict | None = None) -> str:
    """The identity of a dataset as the graph sees it: the hash of its last stage (the BEV cache), which
    chains the aligned and raw stages' hashes and the source's fingerprint. A config edit that changes no
    stage's hash (a comment, the number of workers) leaves it, and so the graph, alone."""
    stores = stores_config(cfg)
    return cache_hash(cfg, aligned_hash(stores, raw_hash(stores, fingerprint)))


def camera_settings(cfg: DictConfig, camera: str) -> DictConfig:
    """A camera's section of the dataset config (``cameras.<name>``), empty when it has none."""
    return (cfg.get("cameras") or {}).get(camera) or OmegaConf.create({})


def split_shards(items: list[int], size: int) -> list[list[int]]:
    """``items`` in order, ``size`` to a shard."""
    size = int(size)
    if size < 1:
        raise ValueError(f"shard_episodes must be a whole number >= 1, got {size!r}")
    return [list(items[i : i + size]) for i in range(0, len(items), size)]
