"""Building blocks of the encoders: convolution stages, the patch stem, the image backbones (a small CNN
from scratch, or torchvision's ResNet-18 from a local file) and the cross-attention fusion."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn


def conv_block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=2, padding=1),
        nn.GroupNorm(4, c_out),
        nn.SiLU(),
        nn.Conv2d(c_out, c_out, 3, stride=2, padding=1),
        nn.GroupNorm(4, c_out),
        nn.SiLU(),
    )


class PatchStem(nn.Conv2d):
    """A patch embedding: a convolution whose kernel is its stride, computed as one matrix product over the
    non-overlapping patches (the same result; oneDNN's large-kernel convolution backward is several times slower)."""

    def __init__(self, c_in: int, c_out: int, patch: int):
        super().__init__(c_in, c_out, patch, stride=patch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        p = self.kernel_size[0]
        h, w = H // p, W // p
        patches = (
            x[:, :, : h * p, : w * p].reshape(B, C, h, p, w, p).permute(0, 2, 4, 1, 3, 5).reshape(B, h, w, C * p * p)
        )
        out = nn.functional.linear(patches, self.weight.reshape(self.out_channels, -1), self.bias)
        return out.permute(0, 3, 1, 2)


def image_backbone(channels: tuple[int, ...], patch: int, strided: bool = False, in_channels: int = 3) -> nn.Sequential:
    """A small CNN from scratch (CPU-sized). ``strided=False`` (``backbone: cnn``): a ``patch``-pixel patch stem,
    then stride-1 3×3 convs on the token grid. ``strided=True`` (``backbone: strided_cnn``): a patch stem of
    ``patch / 2^(n-1)`` pixels, then ``n-1`` stride-2 3×3 convs (n = len(channels)), so features are pooled
    gradually instead of in one ``patch``-wide linear map, and each token sees a window wider than its patch."""
    halvings = len(channels) - 1 if strided else 0
    stem = patch >> halvings
    if stem < 1 or stem << halvings != patch:
        raise ValueError(
            f"the strided_cnn backbone halves the resolution {halvings} times after its stem "
            f"(len(channels) - 1); patch {patch} is not a multiple of {1 << halvings}"
        )
    layers = [PatchStem(in_channels, channels[0], stem), nn.GroupNorm(4, channels[0]), nn.SiLU()]
    for c_in, c_out in zip(channels[:-1], channels[1:]):
        layers += [nn.Conv2d(c_in, c_out, 3, stride=2 if strided else 1, padding=1), nn.GroupNorm(4, c_out), nn.SiLU()]
    return nn.Sequential(*layers)


def resnet18_backbone(stride: int, weights: str | None) -> tuple[nn.Sequential, int]:
    """torchvision's ResNet-18 up to the stage of the given stride (8: layer2, 16: layer3), its weights from the
    local file ``weights`` (a ``state_dict``, loaded with ``weights_only=True``) when given; and its channels."""
    import torchvision  # lazy: only this backbone needs it, and it adds a second to every import

    net = torchvision.models.resnet18(weights=None)
    if weights:
        path = Path(weights).expanduser()
        if not path.is_file():
            raise FileNotFoundError(
                f"model.backbone_weights: {path} does not exist (a local ResNet-18 state_dict; nothing is downloaded)"
            )
        state = torch.load(path, map_location="cpu", weights_only=True)
        state = state.get("state_dict", state)
        missing, unexpected = net.load_state_dict(state, strict=False)
        if [k for k in missing if not k.startswith("fc.")] or unexpected:
            raise ValueError(
                f"model.backbone_weights: {path} is not a ResNet-18 state_dict (missing {missing[:4]}, "
                f"unexpected {unexpected[:4]})"
            )
    stages = [net.conv1, net.bn1, net.relu, net.maxpool, net.layer1, net.layer2] + (
        [net.layer3] if stride == 16 else []
    )
    return nn.Sequential(*stages), 128 if stride == 8 else 256


class CrossAttention(nn.Module):
    """Pre-norm cross-attention with a residual: query tokens read from context tokens.

    The weights are an ``nn.MultiheadAttention``'s (so checkpoints keep their keys); the forward projects the
    batch-first tokens itself and calls ``scaled_dot_product_attention``, which skips the module's sequence-first
    transposes and the zero-filled gradient buffers of its packed key-value path.
    """

    def __init__(self, d: int, heads: int):
        super().__init__()
        self.norm_query, self.norm_context = nn.LayerNorm(d), nn.LayerNorm(d)
        self.attention = nn.MultiheadAttention(d, heads, batch_first=True)

    def forward(self, query: torch.Tensor, context: torch.Tensor, ignore: torch.Tensor | None = None) -> torch.Tensor:
        """``ignore`` (B, N) bool: context tokens left out (each row must keep at least one)."""
        attention = self.attention
        B, Q, d = query.shape
        N, heads = context.shape[1], attention.num_heads
        weight, bias = attention.in_proj_weight, attention.in_proj_bias
        q = nn.functional.linear(self.norm_query(query), weight[:d], bias[:d]).view(B, Q, heads, d // heads)
        kv = nn.functional.linear(self.norm_context(context), weight[d:], bias[d:]).view(B, N, 2, heads, d // heads)
        k, v = kv.unbind(2)  # (its backward stacks the two gradients; slicing would zero-fill a buffer for each)
        keep = None if ignore is None else ~ignore[:, None, None, :]
        out = nn.functional.scaled_dot_product_attention(
            q.transpose(1, 2), k.transpose(1, 2), v.transpose(1, 2), attn_mask=keep
        )
        return query + attention.out_proj(out.transpose(1, 2).reshape(B, Q, d))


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
        self.cross_rest = (
            nn.ModuleList(CrossAttention(d, heads) for _ in range(groups - 1)) if latents and groups > 1 else None
        )
        self.layers = nn.ModuleList(block() for _ in range(layers))
        self.norm = nn.LayerNorm(d)

    def forward(
        self, queries: torch.Tensor, images: list[torch.Tensor], ignore: list[torch.Tensor | None] | None = None
    ) -> torch.Tensor:
        """``queries`` (B, Q, d) and the image tokens as one or more groups of (B, N_i, d); ``ignore`` per group
        (B, N_i) bool or None: tokens the latents' cross-attention leaves out."""
        ignore = ignore or [None] * len(images)
        if self.latents is None:
            if any(m is not None for m in ignore):
                raise ValueError("leaving tokens out needs the latent fusion (fusion_latents > 0)")
            x = torch.cat([queries, *images], dim=1)
        elif self.cross_rest is None:
            masks = [torch.zeros(g.shape[:2], dtype=torch.bool) if m is None else m for g, m in zip(images, ignore)]
            x = self.cross(
                torch.cat([queries, self.latents.expand(queries.shape[0], -1, -1)], dim=1),
                torch.cat(images, dim=1),
                torch.cat(masks, dim=1) if any(m is not None for m in ignore) else None,
            )
        else:
            if len(images) != 1 + len(self.cross_rest):
                raise ValueError(
                    f"the fusion has {1 + len(self.cross_rest)} cross-attentions, got {len(images)} token groups"
                )
            x = torch.cat([queries, self.latents.expand(queries.shape[0], -1, -1)], dim=1)
            for cross, group, mask in zip([self.cross, *self.cross_rest], images, ignore):
                x = cross(x, group, mask)
        for layer in self.layers:
            x = layer(x)
        return self.norm(x[:, 0])
