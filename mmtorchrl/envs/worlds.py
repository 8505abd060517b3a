"""Worlds: free space, the paper's channels, or a map file; and start/target sampling."""
from __future__ import annotations

import math
import warnings

import torch

from mmtorchrl.config_rules import is_number
from mmtorchrl.envs.world_names import WORLDS, is_map_path
from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.physics.generators import MapSettings, generate_map
from mmtorchrl.physics.maps import CONTACT, ObstacleMap, cross_channel, load_map, prepare_map, square_channel

def make_obstacle_map(world: str, periodic: bool = False, sensor_size: int = 30, device="cpu",
                      options: dict | None = None) -> ObstacleMap | None:
    """None for free space, else a prepared ObstacleMap. `options`: the settings of a generated
    world (world="random": mmtorchrl.physics.generators.MapSettings fields); other worlds take none."""
    if options and world != "random":
        raise ConfigError(f"world: {shown(world)} takes no settings (got {', '.join(sorted(options))}); only "
                          f"world=random is generated from them")
    if not isinstance(world, str) or not world:
        raise ConfigError(f"world: expected one of {', '.join(WORLDS)} or a .png/.npy map path, got {shown(world)}")
    if world == "free_space":
        return None
    if world == "square_channel":
        grid = square_channel(periodic)
    elif world == "cross_channel":
        grid = cross_channel(periodic)
    elif world == "random":
        grid = generate_map(MapSettings.from_options(options))
        with warnings.catch_warnings():  # unreachable pores are part of a generated medium, not a mistake
            warnings.filterwarnings("ignore", message="world: the map's free space is split")
            return prepare_map(grid, periodic=periodic, sensor_size=sensor_size, device=device)
    elif is_map_path(world):
        grid = load_map(world)
    else:
        raise ConfigError(f"world: unknown world {shown(world)}; allowed: {', '.join(WORLDS)} or a .png/.npy map path")
    return prepare_map(grid, periodic=periodic, sensor_size=sensor_size, device=device)


def min_distance_or_threshold(field: str, value, threshold: float) -> float:
    """A smallest start-target distance: None -> the arrival threshold; otherwise a finite number
    >= it (a start inside the arrival circle would end its episode at once), else a one-line error."""
    if value is None:
        return float(threshold)
    if not (is_number(value) and value >= threshold):
        raise ConfigError(f"{field}: must be a finite number >= the arrival threshold ({threshold}) or null, "
                          f"got {shown(value)}")
    return float(value)


def check_room(omap: ObstacleMap | None, min_distance: float, field: str) -> None:
    """A one-line ConfigError when the region starts and targets are drawn in (the largest where a motor
    fits) cannot hold a start and a target `min_distance` apart: its episodes would begin at the target.
    A periodic map's region may run on along y: not checked."""
    if omap is None or omap.periodic:
        return
    span, _ = omap.span(region=1)
    if span < min_distance:
        raise ConfigError(f"world: the map's free space (its largest region where a motor fits) spans {span:.2f}a, "
                          f"less than {field} = {min_distance:g}a, the smallest start-target distance; allowed: a "
                          f"map with more room or a smaller {field}")


def world_size(omap: ObstacleMap | None) -> float:
    """S_m of the curriculum (the paper's Eq. 8): 100a in free space, else the map's larger side."""
    return 100.0 if omap is None else float(max(omap.shape))


def sample_start_goal(n: int, omap: ObstacleMap | None, max_distance: float, min_distance: float,
                      generator: torch.Generator, device, tries: int = 32):
    """Start poses (n, 3) and goals (n, 2) in free space, goals at distance in
    [min_distance, max(max_distance, min_distance)] from the start (uniform in distance and
    direction). In a map, starts are uniform over the points where a motor fits in its largest
    connected region (`ObstacleMap.regions`: a goal in another region could never be reached) and
    goals are rejection-sampled there (a motor whose `tries` candidates all miss gets a random
    valid goal; one that lands closer than min_distance, the farther end of the region's span, and
    where that is closer too, the start moves to the other end: `check_room` keeps the span >=
    min_distance)."""
    f = dict(device=device, generator=generator)
    theta = (torch.rand(n, **f) * 2 - 1) * math.pi
    hi = max(float(max_distance), float(min_distance))

    def offsets(shape):
        d = min_distance + (hi - min_distance) * torch.rand(shape, **f)
        phi = (torch.rand(shape, **f) * 2 - 1) * math.pi
        return torch.stack([d * torch.cos(phi), d * torch.sin(phi)], -1)

    if omap is None:
        start = torch.zeros(n, 2, device=device)
        goal = start + offsets((n,))
        return torch.cat([start, theta[:, None]], -1), goal
    pts = omap.free_points(CONTACT, region=1)
    cell = 1.0 / omap.res
    def random_valid(k):
        idx = torch.randint(len(pts), (k,), **f)
        return pts[idx] + (torch.rand(k, 2, **f) - 0.5) * cell
    start = random_valid(n)
    cand = start[:, None, :] + offsets((n, tries))
    ok = (omap.clearance_at(cand) >= CONTACT) & (omap.region_at(cand) == 1)
    first = torch.argmax(ok.to(torch.int8), dim=1)
    goal = cand[torch.arange(n, device=device), first]
    miss = ~ok.any(dim=1)
    if miss.any():
        goal[miss] = random_valid(int(miss.sum()))
        near = miss & ((goal - start).norm(dim=-1) < min_distance)
        if near.any():  # no further random draws: every other episode stays as drawn
            _, ends = omap.span(region=1)
            d = torch.cdist(start[near], ends)  # (k, 2)
            far = d.argmax(dim=1)
            goal[near] = ends[far]
            moved = d.max(dim=1).values < min_distance
            start[torch.nonzero(near).squeeze(1)[moved]] = ends[1 - far[moved]]
    return torch.cat([start, theta[:, None]], -1), goal
