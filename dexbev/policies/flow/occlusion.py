"""Occlusion-aware augmentation of the BEV: what a camera could not see, made unreliable as a cue.

A BEV from fixed cameras leaves the same cells unobserved for the same scene, the occlusion shadow behind the
arm above all, so a model can learn the shadow's shape, and the shadow moves when the camera does. These
augmentations hide further cells of a training sample (RGB 0, height and vertex map NaN, as for any unseen
cell), so that which cells are unseen stops telling the model anything the robot layer and the rest do not:

* ``shadow_p``: what a random virtual camera could not see: the robot's shadow from it, the robot layer's slab
  (``bev_robot``, the robot's surface between its bottom and top over each cell) projected from the camera onto the
  ground (the sample's median height), sampled at ``shadow_samples`` heights per cell; and, with a field of view
  in ``shadow_fov_deg`` (null: none), the ground outside its frustum. The camera is placed at a random azimuth,
  an elevation in ``shadow_elevation_deg`` and a distance in ``shadow_distance_m`` from the BEV origin, looks at
  a point within ``shadow_target_m`` of it and is rolled by up to ``shadow_roll_deg``: any viewpoint on the
  hemisphere, not the benchmark's distribution of moved cameras.
* ``crop_p``: the edge of a frustum: every cell beyond a random line (random direction, up to ``crop_max``
  of the square cut off) is hidden.
* ``occluder_p``: an unknown object: one random rectangle of up to ``occluder_max_m`` a side is hidden.

Each is drawn per sample with its probability, from the trainer's augmentation generator. Cells that stand
``keep_raised_m`` above the ground (the cube, the things to act on) stay visible: hiding them would ask the model
to guess where its target is, which no camera move does (the benchmark keeps the RoI in view).
"""

from __future__ import annotations

import math

import torch

DEFAULTS = {
    "shadow_p": 0.0,
    "shadow_elevation_deg": (25.0, 75.0),
    "shadow_distance_m": (0.8, 1.6),
    "shadow_samples": 24,
    "shadow_fov_deg": None,
    "shadow_target_m": 0.1,
    "shadow_roll_deg": 30.0,
    "crop_p": 0.0,
    "crop_max": 0.4,
    "occluder_p": 0.0,
    "occluder_max_m": 0.15,
    "keep_raised_m": 0.01,
}


def _uniform(b: int, lo: float, hi: float, generator: torch.Generator) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(b, generator=generator)


def shadow_mask(
    robot: torch.Tensor, ground: torch.Tensor, eye: torch.Tensor, extent: float, samples: int
) -> torch.Tensor:
    """(B, R, R) bool: the shadow that the robot slab ``robot`` (B, R, R, 2) ``[top, bottom]`` (NaN where no
    robot) casts on the plane at height ``ground`` (B,) as seen from ``eye`` (B, 3): each robot cell's column is
    sampled at ``samples`` heights, projected along the ray from the eye onto the plane, and the cells it lands
    in, grown by one cell to close the gaps between samples, are hidden."""
    B, R = robot.shape[0], robot.shape[1]
    top, bottom = robot[..., 0].float(), robot[..., 1].float()
    b, row, col = torch.nonzero(~torch.isnan(top), as_tuple=True)
    hidden = torch.zeros(B, R * R, dtype=torch.bool)
    if not len(b):
        return hidden.reshape(B, R, R)
    half, s = extent / 2, extent / R
    x, y = -half + (col.float() + 0.5) * s, half - (row.float() + 0.5) * s
    frac = torch.linspace(0.0, 1.0, samples)
    z = bottom[b, row, col, None] + (top[b, row, col] - bottom[b, row, col])[:, None] * frac  # (N, K)
    e, g = eye[b], ground[b, None]
    # The point's ray from the eye meets the plane z = g at eye + (p - eye) * (eye_z - g) / (eye_z - z).
    scale = (e[:, 2:3] - g) / (e[:, 2:3] - z).clamp_min(1e-3)
    keep = (z > g) & (z < e[:, 2:3])
    sx = e[:, 0:1] + (x[:, None] - e[:, 0:1]) * scale
    sy = e[:, 1:2] + (y[:, None] - e[:, 1:2]) * scale
    c, r = torch.floor((sx + half) / s), torch.floor((half - sy) / s)
    keep &= (c >= 0) & (c < R) & (r >= 0) & (r < R)
    cell = (b[:, None] * (R * R) + r * R + c).long()[keep]
    hidden.view(-1)[cell] = True
    grown = torch.nn.functional.max_pool2d(hidden.reshape(B, 1, R, R).float(), 3, stride=1, padding=1)
    return grown[:, 0] > 0


def frustum_mask(eye: torch.Tensor, ground: torch.Tensor, R: int, extent: float, cfg: dict, generator) -> torch.Tensor:
    """(B, R, R) bool: the cells whose ground point lies inside the frustum of a camera at ``eye`` (B, 3) looking at
    a random point near the BEV origin, rolled at random, with a random square field of view."""
    b = eye.shape[0]
    target = torch.zeros(b, 3)
    target[:, :2] = (torch.rand(b, 2, generator=generator) * 2 - 1) * cfg["shadow_target_m"]
    target[:, 2] = ground
    forward = torch.nn.functional.normalize(target - eye, dim=-1)
    right = torch.nn.functional.normalize(
        torch.cross(forward, torch.tensor([0.0, 0.0, 1.0]).expand(b, 3), dim=-1), dim=-1
    )
    up = torch.cross(right, forward, dim=-1)
    roll = torch.deg2rad((torch.rand(b, generator=generator) * 2 - 1) * cfg["shadow_roll_deg"])[:, None]
    right, up = torch.cos(roll) * right + torch.sin(roll) * up, torch.cos(roll) * up - torch.sin(roll) * right
    half_fov = torch.deg2rad(_uniform(b, *cfg["shadow_fov_deg"], generator)) / 2
    centers = -extent / 2 + (torch.arange(R, dtype=torch.float32) + 0.5) * extent / R
    y, x = torch.meshgrid(-centers, centers, indexing="ij")
    d = (
        torch.stack([x.expand(b, R, R), y.expand(b, R, R), ground[:, None, None].expand(b, R, R)], -1)
        - eye[:, None, None]
    )
    z = (d * forward[:, None, None]).sum(-1)
    limit = torch.tan(half_fov)[:, None, None] * z
    return (
        (z > 0) & ((d * right[:, None, None]).sum(-1).abs() < limit) & ((d * up[:, None, None]).sum(-1).abs() < limit)
    )


def occlusion_masks(batch: dict, settings: dict, extent: float, generator: torch.Generator) -> torch.Tensor | None:
    """(B, R, R) bool: the cells to hide in each sample of ``batch``, or None when no augmentation applies."""
    cfg = {**DEFAULTS, **{k: v for k, v in settings.items() if k in DEFAULTS}}
    if not any(cfg[k] > 0 for k in ("shadow_p", "crop_p", "occluder_p")) or "bev_rgb" not in batch:
        return None
    B, R = batch["bev_rgb"].shape[0], batch["bev_rgb"].shape[1]
    hidden = torch.zeros(B, R, R, dtype=torch.bool)
    height = batch["bev_height"] if "bev_height" in batch else batch["bev_vertex"][..., 2]
    ground = torch.nan_to_num(height.float().flatten(1).nanmedian(dim=1).values, nan=0.0)
    if cfg["shadow_p"] > 0 and "bev_robot" in batch:
        chosen = torch.rand(B, generator=generator) < cfg["shadow_p"]
        if chosen.any():
            n = int(chosen.sum())
            azimuth = _uniform(n, 0.0, 2 * math.pi, generator)
            elevation = torch.deg2rad(_uniform(n, *cfg["shadow_elevation_deg"], generator))
            distance = _uniform(n, *cfg["shadow_distance_m"], generator)
            eye = torch.stack(
                [
                    distance * torch.cos(elevation) * torch.cos(azimuth),
                    distance * torch.cos(elevation) * torch.sin(azimuth),
                    distance * torch.sin(elevation),
                ],
                dim=-1,
            )
            robot = batch["bev_robot"][chosen]
            hidden[chosen] |= shadow_mask(robot, ground[chosen], eye, extent, int(cfg["shadow_samples"]))
            if cfg["shadow_fov_deg"]:
                hidden[chosen] |= ~frustum_mask(eye, ground[chosen], R, extent, cfg, generator)
    axis = torch.linspace(-1.0, 1.0, R)
    y, x = torch.meshgrid(-axis, axis, indexing="ij")
    if cfg["crop_p"] > 0:
        chosen = torch.rand(B, generator=generator) < cfg["crop_p"]
        angle = _uniform(B, 0.0, 2 * math.pi, generator)
        # The line x cos + y sin = 1 - 2 f cuts off about a fraction f of the square.
        offset = 1.0 - 2.0 * _uniform(B, 0.0, cfg["crop_max"], generator)
        beyond = (
            x[None] * torch.cos(angle)[:, None, None] + y[None] * torch.sin(angle)[:, None, None]
            > offset[:, None, None]
        )
        hidden |= beyond & chosen[:, None, None]
    if cfg["occluder_p"] > 0:
        chosen = torch.rand(B, generator=generator) < cfg["occluder_p"]
        size = 2.0 * torch.rand(B, 2, generator=generator) * cfg["occluder_max_m"] / extent  # in [-1, 1] units
        center = torch.rand(B, 2, generator=generator) * 2.0 - 1.0
        inside = ((x[None] - center[:, 0, None, None]).abs() < size[:, 0, None, None] / 2) & (
            (y[None] - center[:, 1, None, None]).abs() < size[:, 1, None, None] / 2
        )
        hidden |= inside & chosen[:, None, None]
    raised = height.float() > ground[:, None, None] + cfg["keep_raised_m"]  # NaN compares False
    return hidden & ~raised


def hide_cells(batch: dict, hidden: torch.Tensor) -> dict:
    """A new batch in which the ``hidden`` cells are unobserved: RGB 0, height and vertex map NaN."""
    out = dict(batch)
    if "bev_rgb" in batch:
        out["bev_rgb"] = batch["bev_rgb"].masked_fill(hidden[..., None], 0)
    if "bev_height" in batch:
        out["bev_height"] = batch["bev_height"].masked_fill(hidden, float("nan"))
    if "bev_vertex" in batch:
        out["bev_vertex"] = batch["bev_vertex"].masked_fill(hidden[..., None], float("nan"))
    return out
