"""Where a dataset's artefacts live under the storage root: one validated name, one place for every path."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from dexbev.names import check_name, check_storage_root


def project_root() -> Path:
    """The repository root: the folder above the ``dexbev`` package."""
    return Path(__file__).resolve().parents[1]


def conf_dir() -> Path:
    """``$DEXBEV_CONF_DIR``, or ``conf/`` at the repository root."""
    path = Path(os.environ.get("DEXBEV_CONF_DIR", project_root() / "conf"))
    if not path.is_dir():
        raise FileNotFoundError(f"config directory {path} does not exist (set DEXBEV_CONF_DIR)")
    return path


def project_path(name: str | Path) -> Path:
    """A path as configs write it: absolute, or relative to the project root."""
    return Path(name) if Path(name).is_absolute() else project_root() / name


def default_storage() -> Path:
    """``$DEXBEV_STORAGE``, or ``outputs/store``."""
    return check_storage_root(os.environ.get("DEXBEV_STORAGE", "outputs/store"))


@dataclass(frozen=True)
class DatasetPaths:
    """Where one dataset's stages live under a storage root. ``stores`` names the dataset whose raw and aligned
    stores it reads (``source.demos_of``; ``dexbev.data.stages.dataset_paths`` fills it from the config); its BEV
    cache is always its own."""

    storage: Path
    name: str
    stores: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "storage", check_storage_root(self.storage))  # a str is accepted, kept as a Path
        check_name(self.name, "dataset")
        object.__setattr__(self, "stores", check_name(self.stores or self.name, "dataset"))

    @property
    def raw(self) -> Path:
        return self.storage / "raw" / self.stores

    @property
    def aligned(self) -> Path:
        return self.storage / "aligned" / self.stores

    @property
    def cache(self) -> Path:
        return self.storage / "cache" / self.name

    @property
    def inspect(self) -> Path:
        return self.storage / "inspect" / self.name

    @property
    def work(self) -> Path:
        return self.storage / "work"

    @property
    def export(self) -> Path:
        return self.storage / "export" / self.name
