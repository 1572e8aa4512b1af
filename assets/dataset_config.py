"""`dataset_config` (per dataset): the resolved Hydra config, whose hash is its data version."""

import dagster as dg
from omegaconf import OmegaConf

from assets.lib import data_stage
from assets.resources import Hydra, Storage
from dexbev.data.fingerprint import source_fingerprint
from dexbev.data.stages import dataset_version
from dexbev.io import write_text


@data_stage(None, kinds={"hydra"})
def dataset_config(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """The dataset's resolved Hydra config (with its robot, calibration and BEV settings). Its data
    version chains the hashes of the stages (the config each reads, and the fingerprint of the source
    files), so editing a robot's config, or appending episodes to a dataset, changes exactly the datasets
    concerned, and an edit no stage reads changes nothing."""
    name = context.partition_key
    cfg = hydra.dataset(name)
    files = source_fingerprint(cfg)
    digest = dataset_version(cfg, files)
    text = OmegaConf.to_yaml(cfg)
    path = write_text(storage.path / "configs" / f"{name}.yaml", text)
    return dg.MaterializeResult(
        data_version=dg.DataVersion(digest),
        metadata={
            "robot": cfg.robot.name,
            "source": cfg.source.type,
            "bev_frame": cfg.bev.frame,
            "config_hash": digest,
            "source_files": len(files.get("files") or files.get("mcap") or []),
            "path": dg.MetadataValue.path(str(path)),
            "config": dg.MetadataValue.md(f"```yaml\n{text}```"),
        },
    )
