"""A cheap fingerprint of the files behind a dataset config, so new or edited data recomputes its chain.

The raw stage's hash covers the config *and* this fingerprint: appending an episode to a LeRobot
dataset, replacing an MCAP log or editing a calibration file changes it, while reading nothing but
file names, sizes and modification times (and LeRobot's small ``meta/info.json``). Sim sources are
generated from their config alone, so their fingerprint is the generator's identity: the defaults of
``conf/generate.yaml`` the source does not set and the renderer's meshes (``dexbev.sim.generator_identity``).
"""

from __future__ import annotations

import glob
import hashlib
import json
from pathlib import Path

from omegaconf import DictConfig


def _stat(path: Path, root: Path | None = None) -> list:
    st = path.stat()
    return [str(path.relative_to(root) if root else path), st.st_size, st.st_mtime_ns]


def _tree(root: Path, folders: tuple[str, ...]) -> list:
    return [_stat(p, root) for folder in folders for p in sorted((root / folder).rglob("*")) if p.is_file()]


def source_fingerprint(cfg: DictConfig) -> dict:
    """What the source's files look like now: ``{kind: [[path, size, mtime_ns], ...], ...}``."""
    source = cfg.source
    out: dict = {}
    kind = source.get("type")
    if kind == "lerobot":
        root = Path(str(source.root)).expanduser()
        info = root / "meta" / "info.json"
        out["lerobot"] = str(root)
        out["info_json"] = hashlib.sha256(info.read_bytes()).hexdigest() if info.is_file() else None
        out["files"] = _tree(root, ("meta", "data", "videos")) if root.is_dir() else None
    elif kind == "sim":  # a `demos_of` dataset shares its owner's generator config, so gets the same identity
        from dexbev.data.sources.sim import generator_config  # lazy: it composes conf/generate.yaml
        from dexbev.sim.generator_identity import generator_identity

        generator = generator_config(source, str(cfg.robot.name), Path("."), str(cfg.name))
        out["generator"] = generator_identity(generator, placement=False)
    elif kind == "mcap":
        files = sorted(
            {Path(p) for pat in source.get("files") or [] for p in glob.glob(str(Path(str(pat)).expanduser()))}
        )
        out["mcap"] = [_stat(p) for p in files if p.is_file()]
    calibrations = {}
    for cam, settings in (cfg.get("cameras") or {}).items():
        path = (settings or {}).get("calibration")
        if path:
            p = Path(str(path)).expanduser()
            calibrations[cam] = _stat(p) if p.is_file() else [str(p), None, None]
    if calibrations:
        out["calibration"] = calibrations
    return out


def fingerprint_digest(cfg: DictConfig, fingerprint: dict | None = None) -> str:
    """The hash of ``source_fingerprint(cfg)`` (or of ``fingerprint``, when the caller has it already)."""
    data = source_fingerprint(cfg) if fingerprint is None else fingerprint
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]
