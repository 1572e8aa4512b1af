"""Training-time augmentation of a batch, only in forms that keep the inputs' metric meaning.

* ``bev_shift_m``: a random planar translation of the whole scene in the BEV frame, by a whole number
  of BEV cells (at most this many metres along x and y). The BEV image, height and vertex map move by
  those cells (cells shifted in from outside are empty), and every metric quantity moves with them: the
  proprioception and action positions, the base pose, the objects' positions, and each camera's vertex
  map and pose. The scene stays physically the same scene, only placed elsewhere, so a base-frame policy
  (``frame: base``) sees its proprio and actions unchanged.
* ``bev_rotate_deg``: a random turn of the whole scene about the BEV frame's vertical axis (the image centre), by up
  to this many degrees, applied before the shift: together the SE(2) move of the layout (a table turned in its own
  plane, a base turned beside it). The BEV maps are resampled by their nearest cell (cells turned in from outside are
  empty), the BEV vertex map keeps the cell centres of the new grid, as a freshly built BEV would, and every metric
  quantity turns with the scene: proprio and action positions and rotations, the base pose, the objects' poses, and
  each camera's vertex map and pose. A camera's own image is unchanged: it turned with the scene.
* ``view_shift_px``: a random shift of each camera image by up to this many pixels (DrQ-style: edge
  pixels fill the border), with its vertex map shifted alike and its principal point moved with it, so
  the 3D positional embedding stays pixel-aligned.
* ``mount``: each wrist camera (``tcp_cameras``, those the cache found riding on the TCP) moved on its mount by up
  to ``translation_m`` and ``rotation_deg`` per axis, for a share ``p`` of the samples: its view re-rendered from
  the moved camera by its own depth, with its pose (``dexbev.policies.flow.view_warp``). Views without depth are left.
* ``occlusion``: cells of the BEV hidden as if no camera had seen them (``dexbev.policies.flow.occlusion``): the robot's
  shadow from a random virtual camera, a frustum's edge, an unknown occluder.
"""

from __future__ import annotations

import math

import torch

from dexbev.layout import ARM_DIM, ARM_SLOTS, STATE_DIM
from dexbev.policies.flow.occlusion import hide_cells, occlusion_masks
from dexbev.policies.flow.view_warp import random_mounts, warp_view


def _shift(image: torch.Tensor, dy: int, dx: int, fill) -> torch.Tensor:
    """``image`` (H, W, ...) moved down by ``dy`` and right by ``dx``; uncovered cells get ``fill``
    ("edge" repeats the nearest edge row/column instead)."""
    h, w = image.shape[:2]
    if fill == "edge":
        rows = (torch.arange(h) - dy).clamp(0, h - 1)
        cols = (torch.arange(w) - dx).clamp(0, w - 1)
        return image[rows][:, cols]
    out = torch.full_like(image, fill)
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[yd, xd] = image[ys, xs]
    return out


def _translate_state(x: torch.Tensor, delta: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Add ``delta`` (B, 3) to each arm slot's position in (B, [M,] 20) states; empty slots stay zero."""
    x = x.clone()
    for s in range(0, STATE_DIM, ARM_DIM):
        d = delta if mask is None else delta * mask[:, s // ARM_DIM, None]
        x[..., s : s + 3] += d[:, None] if x.dim() == 3 else d
    return x


def augment_batch(batch: dict, settings: dict, cell_size: float, generator: torch.Generator, tcp_cameras=()) -> dict:
    """A new batch with the augmentations of ``settings`` (``bev_rotate_deg``, ``bev_shift_m``, ``mount``,
    ``view_shift_px``, ``occlusion``) applied; ``tcp_cameras`` are the cameras ``mount`` moves."""
    out = dict(batch)
    b = batch["proprio"].shape[0]
    max_deg = float(settings.get("bev_rotate_deg", 0.0) or 0.0)
    if max_deg > 0:
        theta = (torch.rand(b, generator=generator) * 2 - 1) * math.radians(max_deg)
        out = rotate_scene(out, theta, cell_size)
    max_cells = int(round(float(settings.get("bev_shift_m", 0.0) or 0.0) / cell_size))
    if max_cells > 0:
        cells = torch.randint(-max_cells, max_cells + 1, (b, 2), generator=generator)  # (down rows, right cols)
        out = _shift_scene(out, cells, cell_size)
    if settings.get("mount"):
        out = _move_mounts(out, settings["mount"], tcp_cameras, generator)
    max_px = int(settings.get("view_shift_px", 0) or 0)
    if max_px > 0:
        for cam in sorted({k[:-4] for k in batch if k.endswith(".rgb")}):
            shifts = torch.randint(-max_px, max_px + 1, (b, 2), generator=generator)  # (down, right) pixels
            out[f"{cam}.rgb"] = torch.stack(
                [_shift(out[f"{cam}.rgb"][i], int(dy), int(dx), "edge") for i, (dy, dx) in enumerate(shifts.tolist())]
            )
            if f"{cam}.vertex" in out:
                out[f"{cam}.vertex"] = torch.stack(
                    [
                        _shift(out[f"{cam}.vertex"][i], int(dy), int(dx), float("nan"))
                        for i, (dy, dx) in enumerate(shifts.tolist())
                    ]
                )
            if f"{cam}.K" in out:
                K = out[f"{cam}.K"].clone()
                K[:, 0, 2] += shifts[:, 1].to(K.dtype)
                K[:, 1, 2] += shifts[:, 0].to(K.dtype)
                out[f"{cam}.K"] = K
    if settings.get("occlusion") and "bev_rgb" in out:
        hidden = occlusion_masks(out, settings["occlusion"], cell_size * out["bev_rgb"].shape[1], generator)
        if hidden is not None:
            out = hide_cells(out, hidden)
    return out


def augment_fields(settings: dict, fields, tcp_cameras, cache_fields) -> set[str]:
    """The cache fields the augmentations of ``settings`` need besides the model's ``fields``: the robot layer for
    the shadows, and each moved wrist camera's vertex map, intrinsics and pose (for the views the model reads)."""
    extra = set()
    if (settings.get("occlusion") or {}).get("shadow_p", 0) and "bev_rgb" in fields:
        extra.add("bev_robot")
    if settings.get("mount"):
        for cam in tcp_cameras:
            if f"{cam}.rgb" in fields:
                extra |= {f"{cam}.vertex", f"{cam}.K", f"{cam}.T_bev_cam"}
    return {k for k in extra if k in cache_fields}


def _move_mounts(batch: dict, mount: dict, cameras, generator: torch.Generator) -> dict:
    out = dict(batch)
    for cam in cameras:
        if f"{cam}.vertex" not in batch or f"{cam}.T_bev_cam" not in batch:
            continue
        chosen = torch.rand(batch[f"{cam}.rgb"].shape[0], generator=generator) < float(mount.get("p", 0.5))
        if not chosen.any():
            continue
        delta = random_mounts(int(chosen.sum()), float(mount["translation_m"]), float(mount["rotation_deg"]), generator)
        rgb, vertex, T = warp_view(
            batch[f"{cam}.rgb"][chosen],
            batch[f"{cam}.vertex"][chosen],
            batch[f"{cam}.K"][chosen],
            batch[f"{cam}.T_bev_cam"][chosen],
            delta,
        )
        for key, value in ((".rgb", rgb), (".vertex", vertex), (".T_bev_cam", T)):
            moved = batch[f"{cam}{key}"].clone()
            moved[chosen] = value.to(moved.dtype)
            out[f"{cam}{key}"] = moved
    return out


def _shift_scene(scene: dict, cells: torch.Tensor, cell_size: float) -> dict:
    """``scene`` moved by ``cells`` (B, 2) whole BEV cells (down rows, right columns), every metric quantity with it."""
    out = dict(scene)
    b = cells.shape[0]
    delta = torch.zeros(b, 3)
    delta[:, 0] = cells[:, 1] * cell_size
    delta[:, 1] = -cells[:, 0] * cell_size
    mask = scene["arm_mask"].float() if "arm_mask" in scene else None
    out["proprio"] = _translate_state(scene["proprio"].float(), delta, mask)
    if "actions" in scene:
        out["actions"] = _translate_state(scene["actions"].float(), delta, mask)
    if "T_bev_base" in scene:
        T = scene["T_bev_base"].clone()
        T[:, :3, 3] += delta
        out["T_bev_base"] = T
    if "object_state" in scene:
        obj = scene["object_state"].clone()
        for k in range(0, obj.shape[-1], 9):  # an absent object's slot (all zeros, no rotation) stays zero
            present = (obj[:, k + 3 : k + 9] != 0).any(-1, keepdim=True)
            obj[:, k : k + 3] += delta * present
        out["object_state"] = obj
    for key, fill in (
        ("bev_rgb", 0),
        ("bev_height", float("nan")),
        ("bev_vertex", float("nan")),
        ("bev_robot", float("nan")),
    ):
        if key in scene:
            moved = [_shift(scene[key][i], int(cells[i, 0]), int(cells[i, 1]), fill) for i in range(b)]
            out[key] = torch.stack(moved)
    if "bev_vertex" in scene:
        v = out["bev_vertex"].float()
        v[..., :2] += delta[:, None, None, :2]
        out["bev_vertex"] = v.to(scene["bev_vertex"].dtype)
    for key in scene:
        if key.endswith(".vertex"):
            v = scene[key].float() + delta[:, None, None]
            out[key] = v.to(scene[key].dtype)
        elif key.endswith(".T_bev_cam"):
            T = scene[key].clone()
            T[:, :3, 3] += delta.to(T.dtype)
            out[key] = T
    return out


def _turn(theta: torch.Tensor) -> torch.Tensor:
    """(B, 4, 4) turns about the BEV frame's z axis by ``theta`` (B,) radians."""
    T = torch.eye(4).repeat(theta.shape[0], 1, 1)
    c, s = torch.cos(theta), torch.sin(theta)
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    return T


def _turn_state(x: torch.Tensor, R: torch.Tensor) -> torch.Tensor:
    """(B, [M,] 20) states with each arm's position and both 6D rotation columns turned by ``R`` (B, 3, 3), linearly
    (no re-orthonormalisation, so nothing but the turn changes); grippers and empty slots (zeros) stay."""
    v = x.reshape(x.shape[0], -1, ARM_SLOTS, ARM_DIM)
    turned = (R[:, None, None, None] @ v[..., :9].reshape(v.shape[:3] + (3, 3, 1)))[..., 0]
    return torch.cat([turned.reshape(v.shape[:3] + (9,)), v[..., 9:]], -1).reshape(x.shape)


def rotate_scene(scene: dict, theta: torch.Tensor, cell_size: float) -> dict:
    """``scene`` turned about the BEV frame's vertical axis through the image centre by ``theta`` (B,) radians
    (counter-clockwise seen from above), every metric quantity with it (the module's ``bev_rotate_deg``)."""
    out = dict(scene)
    b, T = theta.shape[0], _turn(theta)
    R2 = T[:, :2, :2]
    out["proprio"] = _turn_state(scene["proprio"].float(), T[:, :3, :3])
    if "actions" in scene:
        out["actions"] = _turn_state(scene["actions"].float(), T[:, :3, :3])
    for key in [k for k in scene if k == "T_bev_base" or k.endswith(".T_bev_cam")]:
        out[key] = T.to(scene[key].dtype) @ scene[key]
    if "object_state" in scene:  # [x, y, z, r6d] per object: each 3-vector turns; an absent object's zeros stay zero
        obj = scene["object_state"].float().reshape(b, -1, 3, 3)
        out["object_state"] = torch.einsum("bij,bosj->bosi", T[:, :3, :3], obj).reshape(b, -1)
    for key in [k for k in scene if k.endswith(".vertex")]:  # one (H*W, 3) x (3, 3) product per sample, not per pixel
        out[key] = torch.einsum("bij,bhwj->bhwi", T[:, :3, :3], scene[key].float()).to(scene[key].dtype)
    bev_keys = [k for k in ("bev_rgb", "bev_height", "bev_vertex", "bev_robot") if k in scene]
    if not bev_keys:
        return out
    res = scene[bev_keys[0]].shape[1]
    centre = (torch.arange(res) + 0.5) * cell_size - res * cell_size / 2
    x, y = centre[None, :].expand(res, res), -centre[:, None].expand(res, res)  # each cell's centre: x right, y up
    # Each new cell takes the old cell its centre came from: the inverse turn of its centre.
    src = torch.einsum("bji,jrc->brci", R2, torch.stack([x, y]))  # R2^T @ (x, y)
    col = torch.floor((src[..., 0] + res * cell_size / 2) / cell_size).long()
    row = torch.floor((res * cell_size / 2 - src[..., 1]) / cell_size).long()
    inside = (col >= 0) & (col < res) & (row >= 0) & (row < res)
    # One index into all samples' cells, one past the end (an appended empty cell) for cells turned in from outside.
    cell = torch.arange(b)[:, None, None] * res * res + row * res + col
    source = torch.where(inside, cell, b * res * res).reshape(-1)
    for key in bev_keys:
        image = scene[key]
        fill = torch.full((1,) + image.shape[3:], 0 if key == "bev_rgb" else float("nan"), dtype=image.dtype)
        cells = torch.cat([image.reshape((-1,) + image.shape[3:]), fill])
        out[key] = cells.index_select(0, source).reshape(image.shape)
    if "bev_vertex" in scene:  # the new grid's cell centres, as a BEV built from the turned scene has
        v = out["bev_vertex"].clone()
        seen = torch.isfinite(v[..., 2])
        v[..., 0] = torch.where(seen, x.to(v.dtype), v[..., 0])
        v[..., 1] = torch.where(seen, y.to(v.dtype), v[..., 1])
        out["bev_vertex"] = v
    return out
