"""The Dex-BEV token encoder (paper §3.3, Fig. 2b): view and BEV tokens with 3D positional embeddings,
a language token and a proprioception token, fused by a transformer."""

from __future__ import annotations

import torch
from torch import nn

from dexbev.geometry.spectrum import lid_depths
from dexbev.policies.flow.bev_input import as_read, bev_input, bev_input_channels
from dexbev.policies.flow.configuration import PolicyConfig
from dexbev.policies.flow.embeddings import PositionalEmbedding3D, patch_mean, rigid_transform_patches
from dexbev.policies.flow.layers import Fusion, image_backbone, resnet18_backbone
from dexbev.policies.flow.transforms import invert, rot6d_to_matrix


def task_vocabulary(tasks) -> list[str]:
    """The words of the training set's instructions (lower case), sorted; id 0 is padding."""
    return sorted({w for t in tasks for w in str(t).lower().split()})


def task_word_ids(tasks, vocabulary: list[str]) -> torch.Tensor:
    """(n_tasks, longest) word ids (1-based; 0 pads) of each instruction."""
    ids = [[vocabulary.index(w) + 1 for w in str(t).lower().split()] for t in tasks] or [[0]]
    width = max(1, max(len(i) for i in ids))
    return torch.tensor([i + [0] * (width - len(i)) for i in ids], dtype=torch.long)


#: ImageNet statistics, which a pretrained torchvision backbone expects its input in.
_IMAGENET = (torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1))


class TokenEncoder(nn.Module):
    """Camera-view tokens and/or BEV tokens (each with its 3D positional embedding, or a learned 2D one for
    the 2D ablation), a language token and a proprioception token, fused by a transformer; the output is
    the fused [readout] token.

    Reads ``<cam>.rgb`` and ``<cam>.vertex`` (or ``<cam>.K`` + ``<cam>.T_bev_cam``) per camera in
    ``cfg.cameras``, ``bev_rgb`` + ``bev_vertex`` for the BEV branch, ``proprio`` and ``task_id`` (its words,
    from the training set's instructions, are the language token: no text model, nothing to download).
    """

    reads_language = True

    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.width
        self.use_views, self.use_bev = bool(cfg.cameras) and cfg.views, cfg.bev
        if not (self.use_views or self.use_bev):
            raise ValueError(
                "the token encoder needs camera views (cameras + views: true) or the BEV branch (bev: true)"
            )
        if cfg.backbone == "resnet18":
            self.backbone, channels = resnet18_backbone(cfg.patch, cfg.backbone_weights)
            self.bev_backbone = resnet18_backbone(cfg.bev_patch, cfg.backbone_weights)[0] if self.use_bev else None
            self.register_buffer("rgb_mean", _IMAGENET[0].clone())
            self.register_buffer("rgb_std", _IMAGENET[1].clone())
        else:
            strided = cfg.backbone == "strided_cnn"
            self.backbone = image_backbone(tuple(cfg.channels), cfg.patch, strided)
            self.bev_backbone = (
                image_backbone(tuple(cfg.channels), cfg.bev_patch, strided, bev_input_channels(cfg.bev_layers))
                if self.use_bev
                else None
            )
            channels = cfg.channels[-1]
            self.rgb_mean = self.rgb_std = None
        self.to_token = nn.Conv2d(channels, d, 1)
        # Per-embodiment soft prompts (X-VLA): learned tokens chosen by the sample's robot.
        self.prompts = (
            nn.Parameter(0.02 * torch.randn(len(cfg.embodiments), cfg.soft_prompts, d))
            if cfg.soft_prompts and cfg.embodiments
            else None
        )
        self.pe = PositionalEmbedding3D(d, cfg.spectrum_depths) if cfg.positional == "3d" else None
        self.pe_tcp = (
            PositionalEmbedding3D(d, cfg.spectrum_depths)
            if cfg.tcp_embedding and cfg.tcp_cameras and self.use_views
            else None
        )
        self.pe_bev_tcp = (
            PositionalEmbedding3D(d, cfg.spectrum_depths) if cfg.bev_tcp_embedding and self.use_bev else None
        )
        if self.pe_tcp is not None or self.pe_bev_tcp is not None:  # a buffer only where used: old checkpoints load
            self.register_buffer("tcp_bounds", torch.tensor(cfg.tcp_bounds, dtype=torch.float32))
        h, w = cfg.view_size
        self.view_pe_2d = (
            nn.Parameter(torch.zeros(len(cfg.cameras), d, h // cfg.patch, w // cfg.patch))
            if cfg.positional == "2d" and self.use_views
            else None
        )
        self.camera_embed = nn.Parameter(torch.zeros(max(1, len(cfg.cameras)), d))
        self.bev_embed = nn.Parameter(torch.zeros(d))
        self.proprio = nn.Linear(cfg.state_dim, d)
        vocabulary = task_vocabulary(cfg.tasks)
        self.words = nn.EmbeddingBag(len(vocabulary) + 1, d, mode="mean", padding_idx=0)
        self.register_buffer("task_words", task_word_ids(cfg.tasks, vocabulary))
        self.readout = nn.Parameter(torch.zeros(1, 1, d))
        per_branch = cfg.fusion_per_branch and self.use_views and self.use_bev
        self.fusion = Fusion(d, cfg.heads, cfg.layers, cfg.fusion_latents, groups=2 if per_branch else 1)
        self.register_buffer("bounds", torch.tensor(cfg.roi_bounds, dtype=torch.float32))
        self.register_buffer("depths", torch.from_numpy(lid_depths(*cfg.spectrum_range, cfg.spectrum_depths)).float())

    @property
    def inputs(self) -> tuple[str, ...]:
        out = ["proprio"] + (["embodiment_id"] if self.prompts is not None else [])
        if self.use_bev:
            robot = "robot" in self.cfg.bev_layers or self.cfg.draw_robot
            out += ["bev_rgb", "bev_vertex"] + (["bev_robot"] if robot else [])
        if self.use_views:
            for cam in self.cfg.cameras:
                out.append(f"{cam}.rgb")
                if self.pe is not None:
                    out += [f"{cam}.vertex"] if cam in self.cfg.depth_cameras else [f"{cam}.K", f"{cam}.T_bev_cam"]
        return tuple(out)

    def _rgb(self, image: torch.Tensor) -> torch.Tensor:
        """(B, H, W, 3) uint8 -> (B, 3, H, W) float in the backbone's input range."""
        x = image.permute(0, 3, 1, 2).float() / 255.0
        return x if self.rgb_mean is None else (x - self.rgb_mean) / self.rgb_std

    def _tokens(self, f: torch.Tensor) -> torch.Tensor:
        return f.flatten(2).transpose(1, 2)  # (B, d, h, w) -> (B, h*w, d)

    def forward(self, obs: dict) -> torch.Tensor:
        cfg = self.cfg
        B = obs["proprio"].shape[0]
        queries = [
            self.readout.expand(B, -1, -1),
            self.proprio(obs["proprio"].float())[:, None],
            self.words(self.task_words[obs["task_id"].long()])[:, None],
        ]
        if self.prompts is not None:
            queries.append(self.prompts[obs["embodiment_id"].long()])
        views, bev = [], []
        T_tcp_bev = self._T_tcp_bev(obs) if self.pe_tcp is not None or self.pe_bev_tcp is not None else None
        if self.use_views:
            for i, cam in enumerate(cfg.cameras):
                rgb = self._rgb(obs[f"{cam}.rgb"])
                f = self.to_token(self.backbone(rgb))
                embedded = self.pe is not None or (self.pe_tcp is not None and cam in cfg.tcp_cameras)
                patches = patch_mean(obs[f"{cam}.vertex"], cfg.patch) if embedded and cam in cfg.depth_cameras else None
                if self.pe is not None:
                    if patches is not None:
                        f = f + self.pe.from_patches(*patches, self.bounds)
                    else:
                        f = f + self.pe.from_spectrum(
                            obs[f"{cam}.K"],
                            obs[f"{cam}.T_bev_cam"],
                            rgb.shape[-2:],
                            cfg.patch,
                            self.depths,
                            self.bounds,
                        )
                elif self.view_pe_2d is not None:
                    f = f + self.view_pe_2d[i]
                if self.pe_tcp is not None and cam in cfg.tcp_cameras:
                    f = f + self._tcp_embedding(obs, cam, rgb.shape[-2:], patches, T_tcp_bev)
                views.append(self._tokens(f) + self.camera_embed[i])
        if self.use_bev:
            obs, observed = as_read(obs, cfg, self.bounds)
            if cfg.bev_layers:
                image = bev_input(obs, cfg.bev_layers, cfg.roi_bounds[2], observed)
            else:
                image = self._rgb(obs["bev_rgb"])
            f = self.to_token(self.bev_backbone(image))
            if self.pe is not None or self.pe_bev_tcp is not None:
                mean, frac = patch_mean(obs["bev_vertex"], cfg.bev_patch)
            if self.pe is not None:
                f = f + self.pe.from_patches(mean, frac, self.bounds)
            if self.pe_bev_tcp is not None:
                mean_tcp = rigid_transform_patches(mean, T_tcp_bev)
                f = f + self.pe_bev_tcp.from_patches(mean_tcp, frac, self.tcp_bounds)
            bev.append(self._tokens(f) + self.bev_embed)
        ignore = self._dropped_views(views) if views and self.training and cfg.view_dropout > 0 else None
        if self.fusion.cross_rest is not None:
            groups, masks = [torch.cat(views, dim=1), bev[0]], [ignore, None]
        else:
            groups = [torch.cat(views + bev, dim=1)]
            if ignore is not None and bev:
                ignore = torch.cat([ignore, torch.zeros(bev[0].shape[:2], dtype=torch.bool)], dim=1)
            masks = [ignore]
        return self.fusion(torch.cat(queries, dim=1), groups, masks)

    @staticmethod
    def _T_tcp_bev(obs: dict) -> torch.Tensor:
        """(B, 4, 4) the BEV frame in the first arm's TCP frame, from the BEV-frame proprio."""
        p = obs["proprio"].float()
        T_bev_tcp = torch.eye(4).repeat(p.shape[0], 1, 1)
        T_bev_tcp[:, :3, :3], T_bev_tcp[:, :3, 3] = rot6d_to_matrix(p[:, 3:9]), p[:, :3]
        return invert(T_bev_tcp)

    def _tcp_embedding(self, obs: dict, cam: str, size, patches, T_tcp_bev=None) -> torch.Tensor:
        """The 3D embedding of a wrist camera's tokens in the first arm's TCP frame (from the BEV-frame proprio);
        ``patches``: ``patch_mean`` of its vertex map in the BEV frame (None for a view without depth)."""
        T_tcp_bev = self._T_tcp_bev(obs) if T_tcp_bev is None else T_tcp_bev
        if patches is not None:
            mean, frac = patches
            return self.pe_tcp.from_patches(rigid_transform_patches(mean, T_tcp_bev), frac, self.tcp_bounds)
        T_tcp_cam = T_tcp_bev @ obs[f"{cam}.T_bev_cam"].float()
        return self.pe_tcp.from_spectrum(obs[f"{cam}.K"], T_tcp_cam, size, self.cfg.patch, self.depths, self.tcp_bounds)

    def _dropped_views(self, views: list[torch.Tensor]) -> torch.Tensor:
        """(B, sum of view tokens) bool: the tokens of each camera left out with probability ``view_dropout``,
        per sample; a sample that would lose every camera keeps one, drawn at random."""
        B, n = views[0].shape[0], len(views)
        drop = torch.rand(B, n) < self.cfg.view_dropout
        keep = torch.randint(n, (B,))
        everything = drop.all(dim=1)
        drop[everything, keep[everything]] = False
        return torch.cat([drop[:, i, None].expand(-1, v.shape[1]) for i, v in enumerate(views)], dim=1)
