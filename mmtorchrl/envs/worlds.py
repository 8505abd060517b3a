"""Worlds: free space, the paper's channels, or a map file; and start/target sampling."""
from __future__ import annotations

import dataclasses
import functools
import math

import torch

from mmtorchrl.config_rules import check_value, is_number
from mmtorchrl.envs.world_names import WORLDS, is_map_path
from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.names import FAMILIES, MIXED
from mmtorchrl.physics.generators import MapSettings, generate_prepared, prepared
from mmtorchrl.physics.maps import (
    CONTACT,
    MapStack,
    ObstacleMap,
    cross_channel,
    load_map,
    prepare_map,
    square_channel,
)


def make_obstacle_map(world: str, periodic: bool = False, sensor_size: int = 30, device="cpu",
                      options: dict | None = None) -> ObstacleMap | MapStack | None:
    """None for free space, else a prepared ObstacleMap. `options`: the settings of a generated
    world (world="random": mmtorchrl.physics.generators.MapSettings fields, and `maps`: K > 1 gives
    a MapStack of the K maps of seeds seed .. seed + K - 1, motor i in map i % K; family "mixed": map k
    of family names.FAMILIES[k % 4]); other worlds take none."""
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
        return _generated_world(dict(options or {}), periodic, sensor_size, device)
    elif is_map_path(world):
        grid = load_map(world)
    else:
        raise ConfigError(f"world: unknown world {shown(world)}; allowed: {', '.join(WORLDS)} or a .png/.npy map path")
    return prepare_map(grid, periodic=periodic, sensor_size=sensor_size, device=device)


def _generated_world(options: dict, periodic: bool, sensor_size: int, device) -> ObstacleMap | MapStack:
    """world=random: the map of `options` (MapSettings fields), or with `maps` = K > 1 the MapStack of
    the maps of seeds seed .. seed + K - 1 (family mixed: map k of family FAMILIES[k % 4]). Maps of
    a smaller shape (a maze rounds its size to whole cells) are filled out with obstacle pixels, which
    is what the outside of a map already is to the physics and the sensor."""
    count = options.pop("maps", 1)
    check_value("world.maps", count, "int>=1")
    families = FAMILIES if options.get("family") == MIXED else None
    if families and int(count) < len(families):
        raise ConfigError(f"world.family: {MIXED} needs world.maps >= {len(families)} (a map of each family), "
                          f"got world.maps = {count}")
    settings = MapSettings.from_options({**options, "family": families[0]} if families else options)
    maps = [generated_map(dataclasses.replace(settings, seed=settings.seed + k,
                                              family=families[k % len(families)] if families else settings.family),
                          periodic, sensor_size, device) for k in range(int(count))]
    if len(maps) == 1:
        return maps[0]
    H, W = (max(m.grid.shape[i] for m in maps) for i in (0, 1))
    for k, m in enumerate(maps):
        if tuple(m.grid.shape) != (H, W):
            grid = torch.ones(H, W, dtype=torch.uint8)
            grid[:m.grid.shape[0], :m.grid.shape[1]] = m.grid.cpu()
            maps[k] = prepared(grid, periodic=periodic, sensor_size=sensor_size).to(device)
    return MapStack.from_maps(maps)


@functools.lru_cache(maxsize=128)  # a training's env and evaluation env share the stack's maps
def generated_map(settings: MapSettings, periodic: bool = False, sensor_size: int = 30, device="cpu") -> ObstacleMap:
    """The prepared ObstacleMap of a generated world, kept for the next env of the same settings (a
    pure function of them; an evaluation builds one env per map and controller)."""
    grid, omap = generate_prepared(settings)
    if (periodic, sensor_size) != (False, 30):  # not the generator's own preparation
        omap = prepared(grid, periodic=periodic, sensor_size=sensor_size)
    return omap.to(device)


def min_distance_or_threshold(field: str, value, threshold: float) -> float:
    """A smallest start-target distance: None -> the arrival threshold; otherwise a finite number
    >= it (a start inside the arrival circle would end its episode at once), else a one-line error."""
    if value is None:
        return float(threshold)
    if not (is_number(value) and value >= threshold):
        raise ConfigError(f"{field}: must be a finite number >= the arrival threshold ({threshold}) or null, "
                          f"got {shown(value)}")
    return float(value)


def check_room(omap: ObstacleMap | MapStack | None, min_distance: float, field: str) -> None:
    """A one-line ConfigError when the region starts and targets are drawn in (the largest where a motor
    fits) cannot hold a start and a target `min_distance` apart: its episodes would begin at the target.
    In a MapStack, every map's. A periodic map's region may run on along y: not checked."""
    if omap is None or omap.periodic:
        return
    maps = omap.maps if isinstance(omap, MapStack) else (omap,)
    for k, one in enumerate(maps):
        span, _ = one.span(region=1)
        if span < min_distance:
            which = "the map's" if len(maps) == 1 else f"map {k}'s (of world.maps = {len(maps)})"
            raise ConfigError(f"world: {which} free space (its largest region where a motor fits) spans {span:.2f}a, "
                              f"less than {field} = {min_distance:g}a, the smallest start-target distance; allowed: "
                              f"a map with more room or a smaller {field}")


def world_size(omap: ObstacleMap | MapStack | None) -> float:
    """S_m of the curriculum (the paper's Eq. 8): 100a in free space, else the map's larger side."""
    return 100.0 if omap is None else float(max(omap.shape))


def sample_start_goal(n: int, omap: ObstacleMap | MapStack | None, max_distance: float, min_distance: float,
                      generator: torch.Generator, device, tries: int = 32, index: torch.Tensor | None = None):
    """Start poses (n, 3) and goals (n, 2) in free space, goals at distance in
    [min_distance, max(max_distance, min_distance)] from the start (uniform in distance and
    direction). In a map, starts are uniform over the points where a motor fits in its largest
    connected region (`ObstacleMap.regions`: a goal in another region could never be reached) and
    goals are rejection-sampled there (a motor whose `tries` candidates all miss gets a random
    valid goal; one that lands closer than min_distance, the farther end of the region's span, and
    where that is closer too, the start moves to the other end: `check_room` keeps the span >=
    min_distance). In a MapStack, motor m's start and goal lie in its map index[m] (default: m % K,
    `MapStack.map_of`), in that map's frame, by the same rules."""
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
    stack = isinstance(omap, MapStack)
    if stack:
        index = omap.map_of(n, device) if index is None else index
        pts, begin, count = omap.free_point_table(CONTACT, region=1)
    else:
        pts, index = omap.free_points(CONTACT, region=1), None  # one map: every motor's
    cell = 1.0 / omap.res

    def random_valid(rows):  # a uniform start point for each motor of `rows` (k,)
        k = len(rows)
        if stack:
            m = index[rows]
            idx = begin[m] + torch.minimum((torch.rand(k, **f) * count[m]).long(), count[m] - 1)
        else:
            idx = torch.randint(len(pts), (k,), **f)
        return pts[idx] + (torch.rand(k, 2, **f) - 0.5) * cell

    start = random_valid(torch.arange(n, device=device))
    cand = start[:, None, :] + offsets((n, tries))
    ok = (omap.clearance_at(cand, index) >= CONTACT) & (omap.region_at(cand, index) == 1)
    first = torch.argmax(ok.to(torch.int8), dim=1)
    goal = cand[torch.arange(n, device=device), first]
    miss = torch.nonzero(~ok.any(dim=1)).squeeze(1)
    if miss.numel():
        goal[miss] = random_valid(miss)
        near = miss[(goal[miss] - start[miss]).norm(dim=-1) < min_distance]
        # no further random draws: every other episode stays as drawn
        for k in (index[near].unique().tolist() if stack else [None] if near.numel() else []):
            rows = near if k is None else near[index[near] == k]
            _, ends = (omap if k is None else omap.maps[k]).span(region=1)
            d = torch.cdist(start[rows], ends)  # (rows, 2)
            far = d.argmax(dim=1)
            goal[rows] = ends[far]
            moved = d.max(dim=1).values < min_distance
            start[rows[moved]] = ends[1 - far[moved]]
    return torch.cat([start, theta[:, None]], -1), goal
