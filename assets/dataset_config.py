"""`dataset_config` (per dataset): the resolved Hydra config, whose hash is its data version."""

import dagster as dg
from omegaconf import OmegaConf

from assets.lib import data_stage
from dexbev.config import config_hash
from dexbev.io import write_text
from workflows.resources import Hydra, Storage


@data_stage(None, kinds={"hydra"})
def dataset_config(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """The dataset's resolved Hydra config (with its robot, calibration and BEV settings). Its data
    version is the config's hash, so editing a robot's config changes exactly the datasets that use it."""
    name = context.partition_key
    cfg = hydra.dataset(name)
    digest = config_hash(cfg)
    text = OmegaConf.to_yaml(cfg)
    path = write_text(storage.path / "configs" / f"{name}.yaml", text)
    return dg.MaterializeResult(
        data_version=dg.DataVersion(digest),
        metadata={"robot": cfg.robot.name, "source": cfg.source.type, "bev_frame": cfg.bev.frame, "config_hash": digest,
                  "path": dg.MetadataValue.path(str(path)), "config": dg.MetadataValue.md(f"```yaml\n{text}```")},
    )
