"""Building the BEV cache (``dexbev.data.cache`` says what it holds): its episodes' shards, then its index.

``build_cache`` does it all in one call (``cache.workers`` processes build the shards). The graph runs the same in
steps, so that Dagster's executor spreads them over cores or machines (``assets/bev_cache.py``): ``cache_shards``
opens the partial cache and says which episodes are left, ``build_cache_shard`` builds some of them (each shard is
written to a temporary folder and renamed), and ``commit_cache`` writes ``cache.json`` and swaps the cache into
place. Whatever runs them, the cache is the same, byte for byte; a crashed build resumes with the shards done.
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from omegaconf import DictConfig

from dexbev.data.cache import CacheSpec, build_shard, cache_spec, load_cache_index
from dexbev.data.checks import check_dataset_config
from dexbev.data.stages import CACHE_FORMAT, cache_hash, split_shards
from dexbev.data.store import EpisodeStore
from dexbev.io import PartialDir, write_json
from dexbev.progress import progress_bar


def build_cache(
    cfg: DictConfig, aligned: EpisodeStore, out_root: str | Path, workers: int | None = None, progress: bool = True
) -> dict:
    """Build (or resume) the BEV cache of an aligned store; returns the cache index (``cache.json``). ``workers``
    processes (``cache.workers``) build the episodes' shards; the graph runs them as steps (``cache_shards``)."""
    todo = cache_shards(cfg, aligned, out_root, 1)
    if todo:
        positions = [i for shard in todo for i in shard]
        workers = int(cfg.cache.workers if workers is None else workers)
        _build_shards(cfg, aligned, out_root, positions, workers, progress)
    return commit_cache(cfg, aligned, out_root)


def cache_shards(cfg: DictConfig, aligned: EpisodeStore, out_root: str | Path, shard_episodes: int) -> list[list[int]]:
    """The aligned store's episodes (positions in its manifest) whose shards are still to build, ``shard_episodes``
    to a step; none when the cache is committed. Opens the partial cache the steps write into, clearing what a
    killed run left."""
    check_dataset_config(cfg)
    if _committed(cfg, aligned, out_root) is not None:
        return []
    partial = PartialDir(out_root, cache_hash(cfg, aligned.info.config_hash))
    partial.abandon_others()
    shards_dir = partial.path / "shards"
    shards_dir.mkdir(exist_ok=True)
    todo = [i for i, e in enumerate(aligned.info.episodes) if not _shard_record(shards_dir, e["index"]).exists()]
    return split_shards(todo, shard_episodes)


def build_cache_shard(
    cfg: DictConfig, aligned: EpisodeStore, out_root: str | Path, positions: list[int], progress: bool = True
) -> int:
    """Build the shards of the aligned episodes at ``positions`` (one step of ``cache_shards``); returns how many."""
    return _build_shards(cfg, aligned, out_root, positions, 1, progress)


def commit_cache(cfg: DictConfig, aligned: EpisodeStore, out_root: str | Path) -> dict:
    """Write the cache's index from its shards and swap it into place; returns the index. An episode whose shard is
    missing is an error naming it."""
    existing = _committed(cfg, aligned, out_root)
    if existing is not None:
        return existing
    key = cache_hash(cfg, aligned.info.config_hash)
    spec = cache_spec(cfg, aligned)
    partial = PartialDir(out_root, key, clean=False)
    shards_dir = partial.path / "shards"
    missing = [e["index"] for e in aligned.info.episodes if not _shard_record(shards_dir, e["index"]).exists()]
    if missing:
        raise RuntimeError(
            f"cache of '{cfg.name}': the shards of episodes {missing[:10]}{' ...' if len(missing) > 10 else ''} "
            f"were not built in {partial.path} (run their steps, or the cache again)"
        )
    shards = {e["index"]: json.loads(_shard_record(shards_dir, e["index"]).read_text()) for e in aligned.info.episodes}
    index = {
        "format": CACHE_FORMAT,
        "name": cfg.name,
        "config_hash": key,
        "aligned_hash": aligned.info.config_hash,
        "robot": aligned.info.robot,
        "arms": aligned.info.arms,
        "tasks": list(spec.tasks),
        "objects": list(aligned.info.objects),
        "grid": spec.grid_record(),
        "bev_frame": dict(aligned.info.bev),  # the frame the samples are in: a checkpoint records it (evaluation)
        "chunk": {"steps": spec.chunk_steps, "spacing_s": spec.chunk_spacing},
        "cameras": _camera_records(spec, shards.values()),
        "fields": {k: {"dtype": d, "shape": list(s)} for k, (d, s) in spec.fields().items()},
        "storage": spec.storage(),
        "shards": [shards[k] for k in sorted(shards)],
        "samples": int(sum(s["samples"] for s in shards.values())),
        "observed": _coverage(shards.values()),
    }
    write_json(partial.path / "cache.json", index)
    partial.commit()
    return index


def _committed(cfg: DictConfig, aligned: EpisodeStore, out_root: str | Path) -> dict | None:
    try:
        existing = load_cache_index(out_root)
    except (FileNotFoundError, ValueError):
        return None
    return existing if existing["config_hash"] == cache_hash(cfg, aligned.info.config_hash) else None


def _shard_record(shards_dir: Path, episode_index: int) -> Path:
    return shards_dir / f"episode_{int(episode_index):06d}" / "shard.json"


def _build_shards(
    cfg: DictConfig, aligned: EpisodeStore, out_root: str | Path, positions: list[int], workers: int, progress: bool
) -> int:
    spec = cache_spec(cfg, aligned)
    shards_dir = PartialDir(out_root, cache_hash(cfg, aligned.info.config_hash), clean=False).path / "shards"
    todo = [i for i in positions if not _shard_record(shards_dir, aligned.info.episodes[i]["index"]).exists()]
    bar = progress_bar(total=len(todo), desc=f"bev cache {cfg.name}", unit="episode", disable=not progress)
    if workers <= 1 or len(todo) <= 1:
        for i in todo:
            build_shard(spec, i, str(shards_dir))
            bar.update(1)
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(min(workers, len(todo)), mp_context=mp.get_context("spawn")) as pool:
            for fut in as_completed([pool.submit(build_shard, spec, i, str(shards_dir)) for i in todo]):
                fut.result()
                bar.update(1)
    bar.close()
    return len(todo)


def _camera_records(spec: CacheSpec, shards) -> dict:
    shards = list(shards)
    return {
        cam: {
            "depth": cam in spec.depth_cameras,
            "size": list(spec.view_size),
            # Fixed to the first arm's TCP in every episode (a wrist camera), for a TCP-frame embedding.
            "on_tcp": all(cam in s.get("on_tcp", ()) for s in shards),
        }
        for cam in spec.cameras
    }


def _coverage(shards) -> dict:
    """Observed coverage over the shards: the mean share of cells seen per sample, and the least-seen sample."""
    shards = [s for s in shards if s["samples"]]
    total = sum(s["samples"] for s in shards)
    return {
        "mean": sum(s["observed_mean"] * s["samples"] for s in shards) / total if total else 0.0,
        "min": min((s["observed_min"] for s in shards), default=0.0),
    }
