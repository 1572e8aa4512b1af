"""The BEV image as a policy reads it: RGB, plus the channels that say what the RGB cannot.

* ``observed`` (1 channel): 1 where a camera saw the cell, 0 where none did. Without it an unseen cell is RGB 0,
  the same as a black object, and a model cannot tell an occlusion shadow from a thing.
* ``robot`` (2 channels): the robot layer drawn from the robot's model at its joint state
  (``dexbev.data.robot_layer``): 1 where the robot is over the cell, and the height of its top there, normalised
  to the RoI's height range. It is the same under every camera, where the robot's own pixels were not.

Unobserved cells keep RGB 0; the ``observed`` channel is what marks them.

``fill_ground`` fills every unobserved cell as the support surface: the sample's ground height (the median observed
height) and the ground's median colour. Which cells a camera could not see is what changes when the camera moves
(its shadow behind the arm and the cube, its frustum's edge); filled, those cells look like the table they almost
always are, and the ``observed`` channel, when the model reads it, still says they were guessed.

``draw_robot`` paints the robot layer into the BEV itself, where the robot's top is the highest thing in a cell
and within the RoI's height range: the cell takes the robot's top as its height (so the BEV vertex map and its
3D embedding carry the robot, as they carried its camera points before) and a fixed grey as its colour. The robot
then looks the same under every camera, drawn from its model instead of seen from one side.
"""

from __future__ import annotations

import torch

from dexbev.geometry import BevGrid

#: The colour the robot is drawn in (``draw_robot``): a neutral grey, the robot channel says what it is.
ROBOT_RGB = 153


def cell_centres(bounds: torch.Tensor, R: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(R, R) x and y of the centres of the ``R``-cell BEV grid over the RoI ``bounds`` (3, 2), whose square is
    centred on the BEV origin (the caches' grid: ``BevGrid.cell_centers``)."""
    xc, yc = BevGrid(extent=float(bounds[0, 1] - bounds[0, 0]), resolution=R).cell_centers()
    return torch.from_numpy(xc), torch.from_numpy(yc)


def ground_height(z: torch.Tensor, floor: float) -> torch.Tensor:
    """(B,) each sample's ground height: the median of its observed heights ``z`` (B, R, R; NaN unseen), or
    ``floor`` where it saw nothing."""
    return torch.nan_to_num(z.float().flatten(1).nanmedian(dim=1).values, nan=floor)


def median_colour(rgb: torch.Tensor, where: torch.Tensor) -> torch.Tensor:
    """(B, 3) float: each channel's median over the cells ``where`` (B, R, R) of ``rgb`` (B, R, R, 3), the lower of
    the two middle values as ``nanmedian`` takes it, and 0 where no cell is chosen. uint8 colours are counted in a
    256-bin histogram per sample and channel (exact, and a tenth of ``nanmedian``'s time); others use ``nanmedian``."""
    B = rgb.shape[0]
    if rgb.dtype != torch.uint8:
        masked = rgb.float().masked_fill(~where[..., None], float("nan"))
        return torch.nan_to_num(masked.reshape(B, -1, 3).nanmedian(dim=1).values, nan=0.0)
    offsets = 256 * torch.arange(3, dtype=torch.int32) + 768 * torch.arange(B, dtype=torch.int32)[:, None, None]
    bins = (rgb.reshape(B, -1, 3).to(torch.int32) + offsets).masked_fill_(~where.reshape(B, -1, 1), 768 * B)
    counts = torch.bincount(bins.flatten(), minlength=768 * B + 1)[:-1].view(B, 3, 256)  # the last bin: not chosen
    cumulative = counts.cumsum(-1)
    middle = (cumulative[..., -1:] - 1).clamp_min(0) // 2  # the lower median's 0-based rank
    return (cumulative <= middle).sum(-1).float() * (cumulative[..., -1] > 0)


def fill_ground(
    obs: dict, observed: torch.Tensor, bounds: torch.Tensor, tolerance_m: float = 0.01, ground=None
) -> dict:
    """``obs`` with the cells no camera saw (``observed`` (B, R, R) False) filled as the ground: in ``bev_vertex``
    the cell centre at the ground height (each sample's median observed height; the RoI's floor if it saw nothing;
    ``ground`` (B,) when the caller has it), in ``bev_rgb`` the median colour of the observed cells within
    ``tolerance_m`` of that height."""
    vertex = obs["bev_vertex"]
    z = vertex[..., 2].float()
    B, R = z.shape[0], z.shape[-1]
    ground = ground_height(z, float(bounds[2, 0])) if ground is None else ground
    on_ground = observed & ((z - ground[:, None, None]).abs() <= tolerance_m)
    colour = median_colour(obs["bev_rgb"], on_ground)  # (B, 3)
    xc, yc = cell_centres(bounds, R)
    guess = torch.stack([xc.expand(B, R, R), yc.expand(B, R, R), ground[:, None, None].expand(B, R, R)], dim=-1)
    hidden = ~observed
    out = dict(obs)
    # Filled in each map's own dtype (the same values as in float32, then rounded: every kept value is exact).
    out["bev_vertex"] = torch.where(hidden[..., None], guess.to(vertex.dtype), vertex)
    out["bev_rgb"] = torch.where(
        hidden[..., None], colour.round().to(obs["bev_rgb"].dtype)[:, None, None], obs["bev_rgb"]
    )
    if "bev_height" in obs:
        h = obs["bev_height"]
        out["bev_height"] = torch.where(hidden, ground.to(h.dtype)[:, None, None], h)
    return out


def draw_robot(obs: dict, bounds: torch.Tensor, under: bool = False, tolerance_m: float = 0.01, ground=None) -> dict:
    """``obs`` with the robot layer painted into ``bev_rgb`` and ``bev_vertex`` (and ``bev_height``) where the
    robot's top, within the RoI's height range ``bounds[2]``, is above what the cameras saw; ``bounds`` (3, 2) is
    the RoI, whose x and y span the BEV square (the cell centres of painted cells come from it). ``under``: only
    where the cameras saw the ground (within ``tolerance_m`` of the median observed height, or ``ground`` (B,)
    when the caller has it) or nothing, so a thing the cameras saw (the cube under the hand) stays in the BEV."""
    top_stored = obs["bev_robot"][..., 0]
    top = top_stored.float()
    vertex = obs["bev_vertex"]
    scene = vertex[..., 2].float()
    lo, hi = float(bounds[2, 0]), float(bounds[2, 1])
    drawn = ~torch.isnan(top) & (top >= lo) & (top < hi) & ~(scene > top)  # NaN scene: nothing seen there
    if under:
        ground = (ground_height(scene, lo) if ground is None else ground)[:, None, None]
        drawn &= ~((scene - ground) > tolerance_m)  # NaN (unseen) compares False: drawn
    xc, yc = cell_centres(bounds, top.shape[-1])
    painted = torch.stack([xc.expand_as(top), yc.expand_as(top), top], dim=-1)
    out = dict(obs)
    out["bev_vertex"] = torch.where(drawn[..., None], painted.to(vertex.dtype), vertex)
    out["bev_rgb"] = obs["bev_rgb"].masked_fill(drawn[..., None], ROBOT_RGB)
    if "bev_height" in obs:
        h = obs["bev_height"]
        out["bev_height"] = torch.where(drawn, top_stored.to(h.dtype), h)
    return out


def as_read(obs: dict, cfg, bounds: torch.Tensor) -> tuple[dict, torch.Tensor]:
    """``obs`` with its BEV as a policy of config ``cfg`` reads it (filled by ``cfg.bev_fill``, the robot drawn by
    ``cfg.draw_robot``), and (B, R, R) bool the cells the cameras saw, before either."""
    observed = torch.isfinite(obs["bev_vertex"][..., 2])
    ground = None
    if cfg.bev_fill == "ground":
        ground = ground_height(obs["bev_vertex"][..., 2], float(bounds[2, 0]))
        if cfg.draw_robot:
            return fill_and_draw(obs, observed, bounds, ground, under=cfg.draw_robot == "under"), observed
        obs = fill_ground(obs, observed, bounds, ground=ground)
    if cfg.draw_robot:
        obs = draw_robot(obs, bounds, under=cfg.draw_robot == "under")
    return obs, observed


def fill_and_draw(
    obs: dict,
    observed: torch.Tensor,
    bounds: torch.Tensor,
    ground: torch.Tensor,
    under: bool,
    tolerance_m: float = 0.01,
) -> dict:
    """``draw_robot(fill_ground(obs, ...), ...)`` in one pass over the maps, bit for bit (``tests/policy``): each map
    written once, where the two steps wrote it twice. (After the fill, the median height is the same ``ground``:
    the filled cells add copies of the median.)"""
    vertex, rgb = obs["bev_vertex"], obs["bev_rgb"]
    z = vertex[..., 2].float()
    hidden = ~observed
    on_ground = observed & ((z - ground[:, None, None]).abs() <= tolerance_m)
    colour = median_colour(rgb, on_ground).round().to(rgb.dtype)  # (B, 3)
    ground_stored = ground.to(vertex.dtype)
    scene = torch.where(hidden, ground_stored.float()[:, None, None], z)  # the filled heights, as draw_robot reads them
    top_stored = obs["bev_robot"][..., 0]
    top = top_stored.float()
    lo, hi = float(bounds[2, 0]), float(bounds[2, 1])
    drawn = ~torch.isnan(top) & (top >= lo) & (top < hi) & ~(scene > top)
    if under:
        drawn &= ~((scene - ground[:, None, None]) > tolerance_m)
    xc, yc = cell_centres(bounds, z.shape[-1])
    centre = hidden | drawn
    x = torch.where(centre, xc.to(vertex.dtype), vertex[..., 0])
    y = torch.where(centre, yc.to(vertex.dtype), vertex[..., 1])
    height = torch.where(drawn, top.to(vertex.dtype), torch.where(hidden, ground_stored[:, None, None], vertex[..., 2]))
    out = dict(obs)
    out["bev_vertex"] = torch.stack([x, y, height], dim=-1)
    out["bev_rgb"] = torch.where(hidden[..., None], colour[:, None, None], rgb).masked_fill_(
        drawn[..., None], ROBOT_RGB
    )
    if "bev_height" in obs:
        h = obs["bev_height"]
        filled = torch.where(hidden, ground.to(h.dtype)[:, None, None], h)
        out["bev_height"] = torch.where(drawn, top_stored.to(h.dtype), filled)
    return out


def bev_input_channels(layers) -> int:
    """Channels of the BEV image with these extra ``layers``."""
    return 3 + int("observed" in layers) + 2 * int("robot" in layers)


def bev_input(obs: dict, layers, z_bounds: tuple[float, float], observed: torch.Tensor) -> torch.Tensor:
    """(B, C, R, R) float: ``bev_rgb`` in [0, 1] and the extra ``layers``; ``observed`` (B, R, R) bool comes from
    the height (or vertex) map, ``bev_robot`` (B, R, R, 2) ``[top, bottom]`` (NaN where no robot) from the cache."""
    parts = [obs["bev_rgb"].permute(0, 3, 1, 2).float() / 255.0]
    if "observed" in layers:
        parts.append(observed[:, None].float())
    if "robot" in layers:
        top = obs["bev_robot"][..., 0].float()
        present = ~torch.isnan(top)
        lo, hi = z_bounds
        height = torch.where(present, ((top - lo) / (hi - lo)).clamp(0.0, 2.0), torch.zeros_like(top))
        parts += [present[:, None].float(), height[:, None]]
    return torch.cat(parts, dim=1)
