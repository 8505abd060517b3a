"""The explorer: the geodesic planner on the map of what the motor's own sensor has shown it.

A learned policy sees its W x W sensor crop and the target; the planner reads the whole map. The
explorer sits between them: it knows only the obstacle pixels its own crops have sampled since its
episode began (the crop a policy would see at each of its poses), counts every pixel it has not
seen as free, and plans on that with the planner's field (docs/EVALUATION.md); where the map turns
out to be blocked, the next crops show it and it plans again (only when what they show comes near
its path: elsewhere new obstacles change no shortest path it follows). It is a classical controller with a
local sensor and perfect memory: what a policy that remembered everything it saw could do. It
knows the map's extent (obstacles outside it) and, in a periodic map, that the map repeats.
"""
from __future__ import annotations

import math

import torch

from mmtorchrl.physics.maps import CONTACT, ObstacleMap, _clearance_grid, pad_grid
from mmtorchrl.physics.sensor import sensor_cells

REACH = 4  # pixels: a new obstacle pixel changes the clearance (capped at 3.5) at most this far away


def seen_pixels(omap: ObstacleMap, pose: torch.Tensor, W: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The map pixels the W x W crops at poses (N, 3) sample: rows, columns (N, W*W) in the map, and
    which of them lie inside it (N, W*W) (a periodic map's columns taken modulo its width)."""
    xi, yi = sensor_cells(omap, pose, W)
    H, Wm = omap.shape
    i, j = (xi - omap.pad).reshape(len(pose), -1), (yi - omap.pad).reshape(len(pose), -1)
    if omap.periodic:
        j = torch.remainder(j, Wm)
    inside = (i >= 0) & (i < H) & (j >= 0) & (j < Wm)
    return i.clamp(0, H - 1), j.clamp(0, Wm - 1), inside


def known_map(grid: torch.Tensor, like: ObstacleMap, old: ObstacleMap | None = None,
              rows: tuple | None = None, cols: tuple | None = None) -> ObstacleMap:
    """`grid` (H, W uint8, the obstacles known) prepared like `like` (its pad, periodicity, clearance
    resolution), for the planner. With `old` (the previous known map) and the pixel box rows x cols
    ([lo, hi) each) holding every pixel that changed since, only the clearance near the box is
    recomputed. regions: where a motor fits (1) or not (0); the planner reads no more of them."""
    H, W = grid.shape
    pad, res = like.pad, like.res
    padded = pad_grid(grid, like.periodic, pad)
    if old is None or rows is None:
        clearance = _clearance_grid(padded.cpu(), pad, H, W, res).to(grid.device)
    else:
        i0, i1 = max(0, rows[0] - REACH), min(H, rows[1] + REACH)
        j0, j1 = cols[0] - REACH, cols[1] + REACH
        if like.periodic and (j0 < 0 or j1 > W):  # the box wraps around: recompute it all
            return known_map(grid, like)
        j0, j1 = max(0, j0), min(W, j1)
        clearance = old.clearance.clone()
        sub = padded[i0:i1 + 2 * pad, j0:j1 + 2 * pad].cpu()
        clearance[i0 * res:i1 * res, j0 * res:j1 * res] = _clearance_grid(sub, pad, i1 - i0, j1 - j0, res).to(
            clearance.device)
    fits = clearance >= CONTACT + 0.5 / res * math.sqrt(2.0)
    return ObstacleMap(grid, padded, pad, like.periodic, clearance, res, fits.to(torch.int32))


class ExplorerBaseline(torch.nn.Module):
    """baseline:explorer in an env with one map (`env.prepared_map` an ObstacleMap): per motor the
    obstacles its crops have shown it (reset where td["step_count"] is 0, or where its goal changes
    when the td has no step count) and `planner_on(known map)`, the planner-kind BaselinePolicy on
    that map, rebuilt when a crop shows a new obstacle pixel within REACH + 1 of the path its field
    gives (`lazy`; with lazy=False at every new obstacle pixel: the same actions, more fields). Acts
    motor by motor (a Python loop over the batch). Built by `make_baseline(env, "explorer")`."""

    def __init__(self, env, planner_on, lazy: bool = True):
        super().__init__()
        self._policy = planner_on
        self.lazy = lazy  # keep a motor's field while what it newly sees stays clear of its path (the same actions)
        self.true_map = env.prepared_map
        self.sensor_size = int(env.sensor_size)
        self.motor = env.motor
        self.empty = known_map(torch.zeros_like(self.true_map.grid), self.true_map)
        first = self._policy(self.empty)
        self.meta = dict(first.meta, baseline=first.meta["baseline"].replace("planner", "explorer", 1))
        self.known = self.maps = self.policies = self.pending = self.goal = None

    def _reset(self, rows, n, device):
        if self.known is None or self.known.shape[0] != n:
            H, W = self.true_map.shape
            self.known = torch.zeros(n, H, W, dtype=torch.bool, device=device)
            self.maps, self.policies, self.pending = [self.empty] * n, [None] * n, [None] * n
            rows = range(n)
        for m in rows:
            self.known[m] = False
            self.maps[m], self.policies[m], self.pending[m] = self.empty, None, None

    def forward(self, td):
        pose, goal = td.get("pose"), td.get("desired_goal")
        n = pose.shape[0]
        if "step_count" in td.keys():
            fresh = td.get("step_count").reshape(-1) == 0
        else:
            fresh = torch.ones(n, dtype=torch.bool, device=pose.device) if self.goal is None or \
                self.goal.shape != goal.shape else (goal != self.goal).any(-1)
        self.goal = goal.clone()
        self._reset(torch.nonzero(fresh).reshape(-1).tolist(), n, pose.device)
        i, j, inside = seen_pixels(self.true_map, pose, self.sensor_size)
        wall = self.true_map.grid.to(torch.bool)[i, j] & inside
        rows = torch.arange(n, device=pose.device)[:, None].expand_as(i)
        new = wall & ~self.known[rows, i, j]
        self.known[rows[wall], i[wall], j[wall]] = True
        state = td.select(*(k for k in ("pose", "desired_goal", "time") if k in td.keys()))
        actions = []
        for m in range(n):
            if bool(new[m].any()):
                added = torch.stack([i[m][new[m]], j[m][new[m]]], -1)
                self.pending[m] = added if self.pending[m] is None else torch.cat([self.pending[m], added])
                if not self._path_clear(m, pose[m], goal[m]):
                    ii, jj = self.pending[m].unbind(-1)  # every obstacle seen since the map was built
                    box = (int(ii.min()), int(ii.max()) + 1), (int(jj.min()), int(jj.max()) + 1)
                    self.maps[m] = known_map(self.known[m].to(torch.uint8), self.true_map, self.maps[m], *box)
                    self.policies[m], self.pending[m] = None, None
            if self.policies[m] is None:
                self.policies[m] = self._policy(self.maps[m])
            actions.append(self.policies[m](state[m:m + 1]).get("action"))
        td.set("action", torch.cat(actions))
        return td

    def _path_clear(self, m: int, pose: torch.Tensor, goal: torch.Tensor) -> bool:
        """Whether motor m's planner may keep its field: every obstacle pixel seen since its map was built
        lies farther than REACH + 1 from the field's path from the motor to its goal. New obstacles only
        make ways dearer, so an untouched shortest path stays the shortest and the field gives the actions
        a field built anew would (in a periodic map: farther from every copy of them)."""
        policy = self.policies[m]
        if not self.lazy or policy is None:
            return False
        path = policy.planner.path(policy.read_xy(pose[:2]), goal)  # from the position its planner reads
        if path is None:
            return False
        seen = self.pending[m].to(path.dtype)
        if not self.true_map.periodic:
            return bool(torch.cdist(path, seen).min() > REACH + 1)
        # a periodic field's path runs over unrolled copies of the map: the nearest copy of each pixel counts
        W = self.true_map.shape[1]
        path = torch.stack([path[:, 0], torch.remainder(path[:, 1], W)], -1)
        shift = torch.tensor([0.0, float(W)], dtype=path.dtype, device=path.device)
        copies = torch.cat([seen - shift, seen, seen + shift])
        return bool(torch.cdist(path, copies).min() > REACH + 1)
