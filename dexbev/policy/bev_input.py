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
    return torch.nan_to_num(z.flatten(1).nanmedian(dim=1).values, nan=floor)


def fill_ground(obs: dict, observed: torch.Tensor, bounds: torch.Tensor, tolerance_m: float = 0.01) -> dict:
    """``obs`` with the cells no camera saw (``observed`` (B, R, R) False) filled as the ground: in ``bev_vertex``
    the cell centre at the ground height (each sample's median observed height; the RoI's floor if it saw nothing),
    in ``bev_rgb`` the median colour of the observed cells within ``tolerance_m`` of that height."""
    vertex = obs["bev_vertex"].float()
    z = vertex[..., 2]
    B, R = z.shape[0], z.shape[-1]
    ground = ground_height(z, float(bounds[2, 0]))
    on_ground = observed & ((z - ground[:, None, None]).abs() <= tolerance_m)
    rgb = obs["bev_rgb"].float().masked_fill(~on_ground[..., None], float("nan"))
    colour = torch.nan_to_num(rgb.reshape(B, R * R, 3).nanmedian(dim=1).values, nan=0.0)  # (B, 3)
    xc, yc = cell_centres(bounds, R)
    guess = torch.stack([xc.expand(B, R, R), yc.expand(B, R, R), ground[:, None, None].expand(B, R, R)], dim=-1)
    hidden = ~observed
    out = dict(obs)
    out["bev_vertex"] = torch.where(hidden[..., None], guess, vertex).to(obs["bev_vertex"].dtype)
    filled_rgb = torch.where(hidden[..., None], colour[:, None, None].round(), obs["bev_rgb"].float())
    out["bev_rgb"] = filled_rgb.to(obs["bev_rgb"].dtype)
    if "bev_height" in obs:
        h = obs["bev_height"].float()
        out["bev_height"] = torch.where(hidden, ground[:, None, None].expand_as(h), h).to(obs["bev_height"].dtype)
    return out


def draw_robot(obs: dict, bounds: torch.Tensor, under: bool = False, tolerance_m: float = 0.01) -> dict:
    """``obs`` with the robot layer painted into ``bev_rgb`` and ``bev_vertex`` (and ``bev_height``) where the
    robot's top, within the RoI's height range ``bounds[2]``, is above what the cameras saw; ``bounds`` (3, 2) is
    the RoI, whose x and y span the BEV square (the cell centres of painted cells come from it). ``under``: only
    where the cameras saw the ground (within ``tolerance_m`` of the median observed height) or nothing, so a thing
    the cameras saw (the cube under the hand) stays in the BEV."""
    top = obs["bev_robot"][..., 0].float()
    vertex = obs["bev_vertex"].float()
    scene = vertex[..., 2]
    lo, hi = float(bounds[2, 0]), float(bounds[2, 1])
    drawn = ~torch.isnan(top) & (top >= lo) & (top < hi) & ~(scene > top)  # NaN scene: nothing seen there
    if under:
        ground = ground_height(scene, lo)[:, None, None]
        drawn &= ~((scene - ground) > tolerance_m)  # NaN (unseen) compares False: drawn
    xc, yc = cell_centres(bounds, top.shape[-1])
    painted = torch.stack([xc.expand_as(top), yc.expand_as(top), top], dim=-1)
    out = dict(obs)
    out["bev_vertex"] = torch.where(drawn[..., None], painted, vertex).to(obs["bev_vertex"].dtype)
    out["bev_rgb"] = obs["bev_rgb"].masked_fill(drawn[..., None], ROBOT_RGB)
    if "bev_height" in obs:
        out["bev_height"] = torch.where(drawn, top, obs["bev_height"].float()).to(obs["bev_height"].dtype)
    return out


def as_read(obs: dict, cfg, bounds: torch.Tensor) -> tuple[dict, torch.Tensor]:
    """``obs`` with its BEV as a policy of config ``cfg`` reads it (filled by ``cfg.bev_fill``, the robot drawn by
    ``cfg.draw_robot``), and (B, R, R) bool the cells the cameras saw, before either."""
    observed = torch.isfinite(obs["bev_vertex"][..., 2])
    if cfg.bev_fill == "ground":
        obs = fill_ground(obs, observed, bounds)
    if cfg.draw_robot:
        obs = draw_robot(obs, bounds, under=cfg.draw_robot == "under")
    return obs, observed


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
