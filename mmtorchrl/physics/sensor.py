"""Oriented W x W sensor crop and the local-frame target (docs/PHYSICS.md#observations).

Crop layout: row i, column j of the image samples the map at
    r_motor + f_i * n(theta) + l_j * m(theta),  f_i = (W-1)/2 - i,  l_j = j - (W-1)/2,
with n = (cos theta, sin theta) the heading and m = (sin theta, -cos theta) the motor's right.
So the image is what the motor sees with "up" = forward: rows 0 .. W/2-1 lie ahead, the last rows
behind, and columns to the right of the centre are on the motor's right. Pixel size 1a; each
sample takes the nearest map pixel; outside the map reads 1.
"""
from __future__ import annotations

import torch

from mmtorchrl.physics.maps import MapStack, ObstacleMap


def sensor_offsets(W: int, device=None, dtype=torch.float32):
    c = (W - 1) / 2.0
    idx = torch.arange(W, device=device, dtype=dtype)
    return c - idx, idx - c  # forward offsets per row, rightward offsets per column


def sensor_crop(omap: ObstacleMap | MapStack, pose: torch.Tensor, W: int = 30, backend: str = "auto",
                index: torch.Tensor | None = None) -> torch.Tensor:
    """(N, 3) poses -> (N, 1, W, W) uint8 crops, for the whole batch without a Python loop
    (one gather in torch; a compiled loop with the same arithmetic on CPU with numba). In a
    MapStack, motor m sees its map index[m] (its pose in that map's frame)."""
    from mmtorchrl.physics.obstacles import check_index, sensor_crop_numba, use_numba

    check_index(omap, index, pose.shape[0])
    if use_numba(pose.device, backend):
        return sensor_crop_numba(omap, pose, W, index)
    xi, yi = sensor_cells(omap, pose, W)
    Hp, Wp = omap.padded.shape[-2:]
    flat = xi * Wp + yi
    if index is not None:  # the motor's own map in the stack
        flat += (index * (Hp * Wp))[:, None, None]
    img = omap.padded.reshape(-1)[flat]
    return img.unsqueeze(1)


def sensor_cells(omap: ObstacleMap | MapStack, pose: torch.Tensor, W: int = 30) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, 3) poses -> the cells of `omap.padded` the crop samples, row and column indices (N, W, W).
    Cell (i, j) is the map's pixel (i - pad, j - pad), outside the map beyond its edges or, for a
    periodic map, the pixel (i - pad, (j - pad) mod W) of a wrapped copy along y."""
    f, r = sensor_offsets(W, pose.device, pose.dtype)
    c, s = torch.cos(pose[:, 2]), torch.sin(pose[:, 2])
    x0 = pose[:, 0] + omap.pad + 0.5  # +0.5 so that truncation below rounds to nearest
    y0 = omap.wrap_y(pose[:, 1]) + omap.pad + 0.5
    # x = x0 + f cos + r sin ; y = y0 + f sin - r cos   (outer sums over rows and columns)
    xs = (x0[:, None] + f[None] * c[:, None])[:, :, None] + (r[None] * s[:, None])[:, None, :]
    ys = (y0[:, None] + f[None] * s[:, None])[:, :, None] - (r[None] * c[:, None])[:, None, :]
    Hp, Wp = omap.padded.shape[-2:]
    return xs.floor().long().clamp_(0, Hp - 1), ys.floor().long().clamp_(0, Wp - 1)


def local_target(pose: torch.Tensor, goal: torch.Tensor, max_range: float = 30.0) -> torch.Tensor:
    """Target in the motor frame (forward, left), projected onto the circle of radius max_range.

    pose (..., 3), goal (..., 2) -> (..., 2). Pure, so hindsight relabelling can call it.
    """
    d = goal - pose[..., :2]
    c, s = torch.cos(pose[..., 2]), torch.sin(pose[..., 2])
    fwd = c * d[..., 0] + s * d[..., 1]
    left = -s * d[..., 0] + c * d[..., 1]
    loc = torch.stack([fwd, left], -1)
    dist = loc.norm(dim=-1, keepdim=True)
    return torch.where(dist > max_range, loc * (max_range / dist.clamp(min=1e-12)), loc)
