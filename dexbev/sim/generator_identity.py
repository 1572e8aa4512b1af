"""What a generated dataset's content depends on, as one dict: the generator's config less how and where it is
written, plus what the renderer draws. The generator keeps episodes of a crashed run only while it is unchanged,
the sim source regenerates when it changes, and the raw stage's hash covers it (``dexbev.data.fingerprint``)."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from dexbev.sim.render_mesh import render_identity, render_meshes_named

#: Generator settings that change how a dataset is written, not what it holds.
EXECUTION_KEYS = ("overwrite", "workers", "writer")
#: Where it is written: the same content under another name or folder is the same data.
PLACEMENT_KEYS = ("out_dir", "repo_id")


def generator_identity(cfg: DictConfig, placement: bool = True) -> dict:
    """``cfg`` (a composed ``conf/generate.yaml``) less ``EXECUTION_KEYS`` (and ``PLACEMENT_KEYS`` unless
    ``placement``), with the renderer's meshes spelled out (their budget, not the choice's name)."""
    data = OmegaConf.to_container(cfg, resolve=True)
    for key in EXECUTION_KEYS + (() if placement else PLACEMENT_KEYS):
        data.pop(key, None)
    data["render_meshes"] = render_identity(render_meshes_named(data.get("render_meshes", "light")))
    return data
