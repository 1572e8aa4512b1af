"""The paper's 3D positional embedding (Eq. 3-4): a token's position in the BEV frame, from a vertex map
(a view with depth, or the BEV) or from its vertex spectrum (a view without depth), normalised to the RoI."""

from __future__ import annotations

import torch
from torch import nn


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


#: About how many values of a vertex map ``patch_mean`` converts and sums at a time.
PATCH_BAND_VALUES = 1 << 19


def patch_mean(vertex: torch.Tensor, patch: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean of a (B, H, W, 3) vertex map (NaN where empty) over the valid pixels of each patch, (B, 3, h, w),
    and the valid fraction (B, 1, h, w). A pixel is empty in all three coordinates or in none.

    Summed over reshaped views, channels last as the map is stored, a band of patch rows at a time: a whole
    batch's float32 copy of a 224² map is 38 MB, and making it cost 3x the arithmetic (fresh pages, cache misses)."""
    B, H, W, _ = vertex.shape
    h, w = H // patch, W // patch
    band = max(1, PATCH_BAND_VALUES // max(1, B * patch * W * 3))  # patch rows per band
    totals, counts = [], []
    for top in range(0, h, band):
        rows = vertex[:, top * patch : min(h, top + band) * patch, : w * patch]
        n = rows.shape[1] // patch
        valid = torch.isfinite(rows[..., :1])
        values = torch.nan_to_num(rows, nan=0.0, posinf=0.0, neginf=0.0).float()
        totals.append(values.reshape(B, n, patch, w, patch, 3).sum((2, 4)))
        counts.append(valid.reshape(B, n, patch, w, patch, 1).sum((2, 4), dtype=torch.float32))
    total, count = torch.cat(totals, 1), torch.cat(counts, 1)
    mean = total / count.clamp_min(0.5)
    return mean.permute(0, 3, 1, 2), (count / (patch * patch)).permute(0, 3, 1, 2)


def rigid_transform_patches(mean: torch.Tensor, T_to_from: torch.Tensor) -> torch.Tensor:
    """(B, 3, h, w) patch means -> the same points in another frame, (B, 4, 4) ``T_to_from``. The mean of the
    transformed pixels is the transform of their mean (the map is affine), so a second frame's embedding needs
    the means only, not every pixel moved."""
    return torch.einsum("bij,bjhw->bihw", T_to_from[:, :3, :3], mean) + T_to_from[:, :3, 3, None, None]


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
        return self.from_patches(*patch_mean(vertex, patch), bounds)

    def from_patches(self, mean: torch.Tensor, frac: torch.Tensor, bounds: torch.Tensor) -> torch.Tensor:
        """``patch_mean``'s (B, 3, h, w) means and (B, 1, h, w) valid fractions -> (B, d, h, w)."""
        norm = normalise_to_roi(mean.permute(0, 2, 3, 1), bounds).permute(0, 3, 1, 2)
        return self.vertex_mlp(torch.cat([norm * (frac > 0), frac], dim=1))

    def from_spectrum(
        self, K, T_bev_cam, size: tuple[int, int], patch: int, depths: torch.Tensor, bounds
    ) -> torch.Tensor:
        """A view without depth -> (B, d, H/patch, W/patch) from the ray points of each token's centre pixel."""
        h, w = size[0] // patch, size[1] // patch
        v, u = torch.meshgrid(
            torch.arange(h) * patch + (patch - 1) / 2, torch.arange(w) * patch + (patch - 1) / 2, indexing="ij"
        )
        pts = ray_points(K.float(), T_bev_cam.float(), torch.stack([u.reshape(-1), v.reshape(-1)], -1).float(), depths)
        x = normalise_to_roi(pts, bounds).clamp(1e-3, 1 - 1e-3)
        x = torch.log(x / (1 - x))  # inverse sigmoid
        B = K.shape[0]
        return self.spectrum_mlp(x.reshape(B, h, w, -1).permute(0, 3, 1, 2))
