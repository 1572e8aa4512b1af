"""Observation encoders: a dict of observation tensors -> one (B, width) context vector for the action expert.

* ``BevEncoder``: the BEV image; its vertex map ``(x_c, y_c, height)`` (plus occupancy) is embedded by a
  patch convolution and added to the RGB patch embedding (the paper's 3D positional embedding), then a
  convolutional backbone, global pooling and the proprioception.
* ``StateEncoder``: the privileged-state baseline (diagnostic ladder step 2): proprioception and the
  simulator's object poses, normalised with training-set statistics, through an MLP.
"""

from __future__ import annotations

import torch
from torch import nn

from dexbev.geometry.spectrum import lid_depths
from dexbev.policy.configuration import PolicyConfig

PATCH = 4


def _block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.GroupNorm(4, c_out), nn.SiLU(),
        nn.Conv2d(c_out, c_out, 3, stride=2, padding=1), nn.GroupNorm(4, c_out), nn.SiLU(),
    )


class BevEncoder(nn.Module):
    """Reads ``bev_rgb`` (B, R, R, 3) uint8, ``bev_height`` (B, R, R) (NaN where empty) and ``proprio`` (B, 20)."""

    inputs = ("bev_rgb", "bev_height", "proprio")

    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        c0 = cfg.channels[0]
        # A 4x4 patch embedding (as ViTs do) keeps the first stage cheap at 224^2 on a CPU.
        self.stem = nn.Conv2d(3, c0, PATCH, stride=PATCH)
        self.pos_embed = nn.Conv2d(4, c0, PATCH, stride=PATCH)  # (x, y, height, occupied) per pixel -> features
        stages, c_in = [], c0
        for c in cfg.channels[1:]:
            stages.append(_block(c_in, c))
            c_in = c
        self.backbone = nn.Sequential(*stages)
        self.proj = nn.Linear(c_in + cfg.state_dim, cfg.width)

    def forward(self, obs: dict) -> torch.Tensor:
        rgb = obs["bev_rgb"].permute(0, 3, 1, 2).float() / 255.0
        h = obs["bev_height"].float()
        occupied = ~torch.isnan(h)
        lo, hi = self.cfg.height_range
        h = torch.where(occupied, (h - lo) / (hi - lo), torch.zeros_like(h))
        R = h.shape[-1]
        axis = torch.linspace(-1.0, 1.0, R, device=h.device)
        y, x = torch.meshgrid(-axis, axis, indexing="ij")  # +y points up the image (DESIGN.md §3)
        pos = torch.stack([x.expand_as(h), y.expand_as(h), h, occupied.float()], dim=1)
        f = self.backbone(self.stem(rgb) + self.pos_embed(pos)).mean(dim=(2, 3))
        return self.proj(torch.cat([f, obs["proprio"].float()], dim=-1))


class StateEncoder(nn.Module):
    """Reads ``proprio`` (B, 20) and ``object_state`` (B, 9K), normalised by ``obs_mean`` / ``obs_std``."""

    inputs = ("proprio", "object_state")

    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        dim = cfg.state_dim + cfg.object_dim
        mean = torch.tensor(cfg.obs_mean or [0.0] * dim, dtype=torch.float32)
        std = torch.tensor(cfg.obs_std or [1.0] * dim, dtype=torch.float32)
        self.register_buffer("obs_mean", mean)
        self.register_buffer("obs_std", std.clamp_min(1e-3))
        layers, width = [], dim
        for _ in range(cfg.state_layers):
            layers += [nn.Linear(width, cfg.width), nn.SiLU()]
            width = cfg.width
        self.mlp = nn.Sequential(*layers, nn.Linear(width, cfg.width))

    def forward(self, obs: dict) -> torch.Tensor:
        x = torch.cat([obs["proprio"].float(), obs["object_state"].float()], dim=-1)
        return self.mlp((x - self.obs_mean) / self.obs_std)



# ----------------------------------------------------------------------------------------------
# The Dex-BEV token encoder (paper §3.3, Fig. 2b): view and BEV tokens with 3D positional embeddings,
# a language token and a proprioception token, fused by a transformer.


def task_vocabulary(tasks) -> list[str]:
    """The words of the training set's instructions (lower case), sorted; id 0 is padding."""
    return sorted({w for t in tasks for w in str(t).lower().split()})


def task_word_ids(tasks, vocabulary: list[str]) -> torch.Tensor:
    """(n_tasks, longest) word ids (1-based; 0 pads) of each instruction."""
    ids = [[vocabulary.index(w) + 1 for w in str(t).lower().split()] for t in tasks] or [[0]]
    width = max(1, max(len(i) for i in ids))
    return torch.tensor([i + [0] * (width - len(i)) for i in ids], dtype=torch.long)


def normalise_to_roi(points: torch.Tensor, bounds: torch.Tensor) -> torch.Tensor:
    """(..., 3) BEV-frame points -> [0, 1] per axis inside the RoI ``bounds`` (3, 2) = [[lo, hi], ...]."""
    return (points - bounds[:, 0]) / (bounds[:, 1] - bounds[:, 0])


def ray_points(K: torch.Tensor, T_bev_cam: torch.Tensor, pixels: torch.Tensor, depths: torch.Tensor) -> torch.Tensor:
    """The vertex spectrum at ``pixels``: (B, 3, 3) K, (B, 4, 4) ``T_bev_cam``, (P, 2) pixel (u, v), (M,) depths ->
    (B, P, M, 3) BEV-frame points ``T_bev_cam @ (K^-1 [u, v, 1] d)``."""
    uv1 = torch.cat([pixels, torch.ones_like(pixels[:, :1])], dim=-1)  # (P, 3)
    rays = torch.einsum("bij,pj->bpi", torch.linalg.inv(K), uv1)  # camera frame, z = 1
    rays = torch.einsum("bij,bpj->bpi", T_bev_cam[:, :3, :3], rays)
    return T_bev_cam[:, None, None, :3, 3] + rays[:, :, None, :] * depths[None, None, :, None]


def _patch_mean(vertex: torch.Tensor, patch: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean of a (B, H, W, 3) vertex map (NaN where empty) over the valid pixels of each patch, (B, 3, h, w),
    and the valid fraction (B, 1, h, w). A pixel is empty in all three coordinates or in none."""
    v = vertex.float().permute(0, 3, 1, 2)
    valid = torch.isfinite(v[:, :1])
    total = nn.functional.avg_pool2d(torch.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0), patch)
    frac = nn.functional.avg_pool2d(valid.to(v.dtype), patch)
    return total / frac.clamp_min(0.5 / (patch * patch)), frac


class PositionalEmbedding3D(nn.Module):
    """Eq. 3-4: the 3D position of a token -> a d-dim embedding, by an MLP (1x1 convolutions).

    From a vertex map (a view with depth, or the BEV): the RoI-normalised mean vertex of the token's
    patch and its valid fraction. From a vertex spectrum (a view without depth): the M ray points of
    the token's centre pixel, RoI-normalised, clamped and passed through the inverse sigmoid (PETR).
    """

    def __init__(self, d: int, spectrum_depths: int):
        super().__init__()
        self.vertex_mlp = nn.Sequential(nn.Conv2d(4, d, 1), nn.SiLU(), nn.Conv2d(d, d, 1))
        self.spectrum_mlp = nn.Sequential(nn.Conv2d(3 * spectrum_depths, d, 1), nn.SiLU(), nn.Conv2d(d, d, 1))

    def from_vertex(self, vertex: torch.Tensor, bounds: torch.Tensor, patch: int) -> torch.Tensor:
        """(B, H, W, 3) BEV-frame vertex map (NaN where empty) -> (B, d, H/patch, W/patch)."""
        mean, frac = _patch_mean(vertex, patch)
        norm = normalise_to_roi(mean.permute(0, 2, 3, 1), bounds).permute(0, 3, 1, 2)
        return self.vertex_mlp(torch.cat([norm * (frac > 0), frac[:, :1]], dim=1))

    def from_spectrum(self, K, T_bev_cam, size: tuple[int, int], patch: int, depths: torch.Tensor, bounds) -> torch.Tensor:
        """A view without depth -> (B, d, H/patch, W/patch) from the ray points of each token's centre pixel."""
        h, w = size[0] // patch, size[1] // patch
        v, u = torch.meshgrid(torch.arange(h) * patch + (patch - 1) / 2, torch.arange(w) * patch + (patch - 1) / 2, indexing="ij")
        pts = ray_points(K.float(), T_bev_cam.float(), torch.stack([u.reshape(-1), v.reshape(-1)], -1).float(), depths)
        x = normalise_to_roi(pts, bounds).clamp(1e-3, 1 - 1e-3)
        x = torch.log(x / (1 - x))  # inverse sigmoid
        B = K.shape[0]
        return self.spectrum_mlp(x.reshape(B, h, w, -1).permute(0, 3, 1, 2))


class PatchStem(nn.Conv2d):
    """A patch embedding: a convolution whose kernel is its stride, computed as one matrix product over the
    non-overlapping patches (the same result; oneDNN's large-kernel convolution backward is several times slower)."""

    def __init__(self, c_in: int, c_out: int, patch: int):
        super().__init__(c_in, c_out, patch, stride=patch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        p = self.kernel_size[0]
        h, w = H // p, W // p
        patches = x[:, :, :h * p, :w * p].reshape(B, C, h, p, w, p).permute(0, 2, 4, 1, 3, 5).reshape(B, h, w, C * p * p)
        out = nn.functional.linear(patches, self.weight.reshape(self.out_channels, -1), self.bias)
        return out.permute(0, 3, 1, 2)


def _image_backbone(channels: tuple[int, ...], patch: int, strided: bool = False) -> nn.Sequential:
    """A small CNN from scratch (CPU-sized). ``strided=False`` (``backbone: cnn``): a ``patch``-pixel patch stem,
    then stride-1 3×3 convs on the token grid. ``strided=True`` (``backbone: strided_cnn``): a patch stem of
    ``patch / 2^(n-1)`` pixels, then ``n-1`` stride-2 3×3 convs (n = len(channels)), so features are pooled
    gradually instead of in one ``patch``-wide linear map, and each token sees a window wider than its patch."""
    halvings = len(channels) - 1 if strided else 0
    stem = patch >> halvings
    if stem < 1 or stem << halvings != patch:
        raise ValueError(f"the strided_cnn backbone halves the resolution {halvings} times after its stem "
                         f"(len(channels) - 1); patch {patch} is not a multiple of {1 << halvings}")
    layers = [PatchStem(3, channels[0], stem), nn.GroupNorm(4, channels[0]), nn.SiLU()]
    for c_in, c_out in zip(channels[:-1], channels[1:]):
        layers += [nn.Conv2d(c_in, c_out, 3, stride=2 if strided else 1, padding=1), nn.GroupNorm(4, c_out), nn.SiLU()]
    return nn.Sequential(*layers)


def _resnet18_backbone(stride: int, weights: str | None) -> tuple[nn.Sequential, int]:
    """torchvision's ResNet-18 up to the stage of the given stride (8: layer2, 16: layer3), its weights from the
    local file ``weights`` (a ``state_dict``, loaded with ``weights_only=True``) when given; and its channels."""
    from pathlib import Path

    import torchvision

    net = torchvision.models.resnet18(weights=None)
    if weights:
        path = Path(weights).expanduser()
        if not path.is_file():
            raise FileNotFoundError(f"model.backbone_weights: {path} does not exist (a local ResNet-18 state_dict; "
                                    f"nothing is downloaded)")
        state = torch.load(path, map_location="cpu", weights_only=True)
        state = state.get("state_dict", state)
        missing, unexpected = net.load_state_dict(state, strict=False)
        if [k for k in missing if not k.startswith("fc.")] or unexpected:
            raise ValueError(f"model.backbone_weights: {path} is not a ResNet-18 state_dict (missing {missing[:4]}, "
                             f"unexpected {unexpected[:4]})")
    stages = [net.conv1, net.bn1, net.relu, net.maxpool, net.layer1, net.layer2] + ([net.layer3] if stride == 16 else [])
    return nn.Sequential(*stages), 128 if stride == 8 else 256


class CrossAttention(nn.Module):
    """Pre-norm cross-attention with a residual: query tokens read from context tokens."""

    def __init__(self, d: int, heads: int):
        super().__init__()
        self.norm_query, self.norm_context = nn.LayerNorm(d), nn.LayerNorm(d)
        self.attention = nn.MultiheadAttention(d, heads, batch_first=True)

    def forward(self, query: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        c = self.norm_context(context)
        return query + self.attention(self.norm_query(query), c, c, need_weights=False)[0]


class Fusion(nn.Module):
    """The fusion transformer over the query tokens (readout first) and the image tokens -> the fused readout.

    With ``latents`` = 0 each layer is self-attention over all tokens together. With ``latents`` > 0 that many
    learned tokens join the queries, which read the image tokens by cross-attention once, then pass through the
    self-attention layers among themselves (Perceiver-style), so the cost is linear in the image tokens.
    """

    def __init__(self, d: int, heads: int, layers: int, latents: int, groups: int = 1):
        super().__init__()
        def block():
            return nn.TransformerEncoderLayer(d, heads, 2 * d, dropout=0.0, batch_first=True, norm_first=True)
        self.latents = nn.Parameter(0.02 * torch.randn(1, latents, d)) if latents else None
        self.cross = CrossAttention(d, heads) if latents else None
        # With several groups of image tokens, one cross-attention per group, in turn (group 0 reads through ``cross``).
        self.cross_rest = nn.ModuleList(CrossAttention(d, heads) for _ in range(groups - 1)) if latents and groups > 1 else None
        self.layers = nn.ModuleList(block() for _ in range(layers))
        self.norm = nn.LayerNorm(d)

    def forward(self, queries: torch.Tensor, images: list[torch.Tensor]) -> torch.Tensor:
        """``queries`` (B, Q, d) and the image tokens as one or more groups of (B, N_i, d)."""
        if self.latents is None:
            x = torch.cat([queries, *images], dim=1)
        elif self.cross_rest is None:
            x = self.cross(torch.cat([queries, self.latents.expand(queries.shape[0], -1, -1)], dim=1), torch.cat(images, dim=1))
        else:
            if len(images) != 1 + len(self.cross_rest):
                raise ValueError(f"the fusion has {1 + len(self.cross_rest)} cross-attentions, got {len(images)} token groups")
            x = torch.cat([queries, self.latents.expand(queries.shape[0], -1, -1)], dim=1)
            for cross, group in zip([self.cross, *self.cross_rest], images):
                x = cross(x, group)
        for layer in self.layers:
            x = layer(x)
        return self.norm(x[:, 0])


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
            raise ValueError("the token encoder needs camera views (cameras + views: true) or the BEV branch (bev: true)")
        if cfg.backbone == "resnet18":
            self.backbone, channels = _resnet18_backbone(cfg.patch, cfg.backbone_weights)
            self.bev_backbone = _resnet18_backbone(cfg.bev_patch, cfg.backbone_weights)[0] if self.use_bev else None
            self.register_buffer("rgb_mean", _IMAGENET[0].clone())
            self.register_buffer("rgb_std", _IMAGENET[1].clone())
        else:
            strided = cfg.backbone == "strided_cnn"
            self.backbone = _image_backbone(tuple(cfg.channels), cfg.patch, strided)
            self.bev_backbone = _image_backbone(tuple(cfg.channels), cfg.bev_patch, strided) if self.use_bev else None
            channels = cfg.channels[-1]
            self.rgb_mean = self.rgb_std = None
        self.to_token = nn.Conv2d(channels, d, 1)
        # Per-embodiment soft prompts (X-VLA): learned tokens chosen by the sample's robot.
        self.prompts = nn.Parameter(0.02 * torch.randn(len(cfg.embodiments), cfg.soft_prompts, d)) \
            if cfg.soft_prompts and cfg.embodiments else None
        self.pe = PositionalEmbedding3D(d, cfg.spectrum_depths) if cfg.positional == "3d" else None
        h, w = cfg.view_size
        self.view_pe_2d = nn.Parameter(torch.zeros(len(cfg.cameras), d, h // cfg.patch, w // cfg.patch)) \
            if cfg.positional == "2d" and self.use_views else None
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
            out += ["bev_rgb", "bev_vertex"]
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
        queries = [self.readout.expand(B, -1, -1), self.proprio(obs["proprio"].float())[:, None],
                   self.words(self.task_words[obs["task_id"].long()])[:, None]]
        if self.prompts is not None:
            queries.append(self.prompts[obs["embodiment_id"].long()])
        views, bev = [], []
        if self.use_views:
            for i, cam in enumerate(cfg.cameras):
                rgb = self._rgb(obs[f"{cam}.rgb"])
                f = self.to_token(self.backbone(rgb))
                if self.pe is not None:
                    if cam in cfg.depth_cameras:
                        f = f + self.pe.from_vertex(obs[f"{cam}.vertex"], self.bounds, cfg.patch)
                    else:
                        f = f + self.pe.from_spectrum(obs[f"{cam}.K"], obs[f"{cam}.T_bev_cam"], rgb.shape[-2:], cfg.patch,
                                                      self.depths, self.bounds)
                elif self.view_pe_2d is not None:
                    f = f + self.view_pe_2d[i]
                views.append(self._tokens(f) + self.camera_embed[i])
        if self.use_bev:
            f = self.to_token(self.bev_backbone(self._rgb(obs["bev_rgb"])))
            if self.pe is not None:
                f = f + self.pe.from_vertex(obs["bev_vertex"], self.bounds, cfg.bev_patch)
            bev.append(self._tokens(f) + self.bev_embed)
        groups = [torch.cat(views, dim=1), bev[0]] if self.fusion.cross_rest is not None else [torch.cat(views + bev, dim=1)]
        return self.fusion(torch.cat(queries, dim=1), groups)


ENCODER_CLASSES = {"bev": BevEncoder, "state": StateEncoder, "dexbev": TokenEncoder}
