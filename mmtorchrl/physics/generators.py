"""Seeded generators of obstacle maps, for training and testing controllers on maps nobody drew.

Every generator returns a (H, W) uint8 grid in the convention of map files (nonzero = obstacle,
pixel size 1a, grid[i, j] centred at (x, y) = (i, j), outside the grid counts as obstacle) and is
a pure function of its settings: the same `seed` gives the same map on every machine (numpy's
PCG64 stream). Families:

- `obstacles`: random discs and axis-aligned rectangles (half-size in [size_min, size_max]) until
  the free fraction of the area falls to `porosity`;
- `porous`: a porous medium of overlapping disc grains (radius in [size_min, size_max]) down to
  the free fraction `porosity` (the void fraction, as porosity is defined for porous media);
- `maze`: a perfect maze (randomised depth-first search) of corridors `corridor` a wide between
  one-pixel walls;
- `channel`: a channel `channel_width` a wide along y, bounded by walls, with random disc
  obstacles inside down to the free fraction `porosity` of the channel.

Each map has a free path from its side y = 0 to its side y = W - 1 (`endpoints`: a start and a
goal joined by it): a chain of pixel cells where a motor fits (CONTACT = 2a from every obstacle
pixel centre, the hard-core criterion), which the geodesic planner's distance field follows, in
the env's largest region, where starts and targets are drawn. Smaller regions (pores no path
reaches) may remain, as in any porous medium. A draw without such a region is redrawn from the next
sub-stream; settings that give none within `MAX_DRAWS` draws are a one-line ConfigError.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, fields

import numpy as np
import torch

from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.names import FAMILIES, MIXED
from mmtorchrl.physics.maps import CONTACT, ObstacleMap, prepare_map

# A channel with obstacles at the default settings is often blocked: 3 of the seeds 0-39 need more than 20
# draws (up to ~50). Sub-stream i is the same whatever MAX_DRAWS is, so a map found within fewer draws
# stays the same.
MAX_DRAWS = 100
EDGE = 4.0  # the region must come this close to the sides y = 0 and y = W - 1 (the nearest a motor fits is ~2)


@dataclass(frozen=True)
class MapSettings:
    """What a generated world is (the `world.*` keys of conf/world/random.yaml)."""

    family: str = "obstacles"
    height: int = 60  # pixels (a) along x
    width: int = 90  # pixels (a) along y
    porosity: float = 0.8  # free fraction of the area (of the channel, for `channel`), in (0, 1)
    size_min: float = 1.5  # smallest obstacle half-size / grain radius, a
    size_max: float = 4.0  # largest, a
    corridor: float = 6.0  # maze corridor width, a (>= 4: a motor is 2a wide)
    channel_width: float = 20.0  # channel family: width across the channel, a
    seed: int = 0

    def __post_init__(self):
        def bad(field, allowed):
            raise ConfigError(f"world.{field}: must be {allowed}, got {shown(getattr(self, field))}")

        if self.family not in FAMILIES:
            raise ConfigError(f"world.family: unknown {shown(self.family)}; allowed: {', '.join(FAMILIES)}, "
                              f"{MIXED} (with world.maps >= {len(FAMILIES)})")
        for f in ("height", "width", "seed"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < (0 if f == "seed" else 8):
                bad(f, "an integer >= 0" if f == "seed" else "an integer >= 8 (pixels)")
        for f in ("porosity", "size_min", "size_max", "corridor", "channel_width"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                bad(f, "a finite number")
        if not 0 < self.porosity < 1:
            bad("porosity", "in (0, 1): the free fraction of the area (1 would be free space)")
        if not 0 < self.size_min <= self.size_max:
            bad("size_max", f"a number >= world.size_min = {self.size_min} > 0")
        if self.corridor < 2 * CONTACT:
            bad("corridor", f"a number >= {2 * CONTACT:g} (a motor is 2a wide and keeps 2a from wall pixel centres)")
        if not 2 * CONTACT <= self.channel_width <= self.height - 2:
            bad("channel_width", f"in [{2 * CONTACT:g}, world.height - 2 = {self.height - 2}]")

    @classmethod
    def from_options(cls, options: dict | None) -> "MapSettings":
        """From a dict of `world.*` keys (unknown keys are a one-line error)."""
        options = dict(options or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise ConfigError(f"world.{unknown[0]}: not a setting of generated worlds; allowed: {', '.join(sorted(names))}")
        return cls(**options)

    def to_dict(self) -> dict:
        return asdict(self)


def prepared(grid: np.ndarray, **kwargs) -> ObstacleMap:
    """The env's ObstacleMap of a generated grid (`prepare_map`'s keyword arguments): its regions are the
    ones starts and targets are drawn in. Unreachable pores are part of a generated medium, so the
    split-map warning is off."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="world: the map's free space is split")
        return prepare_map(grid, **kwargs)


def _flood(fit: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """The cells of `fit` 4-connected to `seed` (the moves of the geodesic planner, whose diagonal
    steps need both side cells free, join the same cells as 4-neighbour moves)."""
    reach = seed & fit
    while True:
        grown = reach.copy()
        grown[1:] |= reach[:-1]
        grown[:-1] |= reach[1:]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown &= fit
        if np.array_equal(grown, reach):
            return reach
        reach = grown


def endpoints(grid: np.ndarray, omap: ObstacleMap | None = None):
    """(start, goal) pixel centres (x, y) joined by a free path that the geodesic planner finds (pixel
    cells where a motor fits, CONTACT from every obstacle pixel centre, moving between 4-neighbours),
    nearest to the middle of the sides y = 0 and y = W - 1, both in the env's region 1 (where starts
    and targets are drawn); None when there is no such path."""
    omap = omap or prepared(grid)
    H, W = grid.shape
    ii, jj = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    pts = torch.tensor(np.stack([ii, jj], -1).reshape(-1, 2), dtype=torch.float32)
    fit = (omap.clearance_at(pts) >= CONTACT).numpy().reshape(H, W)
    left, right = fit & (jj <= EDGE), fit & (jj >= W - 1 - EDGE)
    across = _flood(fit, left) & right
    if not across.any():
        return None
    mid = (ii - (H - 1) / 2) ** 2

    def nearest(mask, y):
        k = int(np.argmin(np.where(mask, mid + (jj - y) ** 2, np.inf)))
        return float(ii.reshape(-1)[k]), float(jj.reshape(-1)[k])

    goal = nearest(across, W - 1)
    goal_mask = np.zeros_like(fit)
    goal_mask[int(goal[0]), int(goal[1])] = True
    start = nearest(_flood(fit, goal_mask) & left, 0)
    if omap.region_at(torch.tensor([start, goal])).tolist() != [1, 1]:
        return None
    return start, goal


def _disc(grid, x, y, r):
    H, W = grid.shape
    i0, i1 = max(0, int(x - r)), min(H, int(x + r) + 2)
    j0, j1 = max(0, int(y - r)), min(W, int(y + r) + 2)
    ii, jj = np.ogrid[i0:i1, j0:j1]
    grid[i0:i1, j0:j1] |= ((ii - x) ** 2 + (jj - y) ** 2 <= r * r).astype(np.uint8)


def _rect(grid, x, y, hx, hy):
    H, W = grid.shape
    grid[max(0, int(round(x - hx))):min(H, int(round(x + hx)) + 1),
         max(0, int(round(y - hy))):min(W, int(round(y + hy)) + 1)] = 1


def _fill(grid, rng, s: MapSettings, rows: slice, discs_only: bool):
    """Place obstacles at uniform positions within `rows` until its free fraction is <= porosity."""
    area = grid[rows]
    lo, hi = rows.start, rows.stop
    while (area == 0).mean() > s.porosity:
        x, y = rng.uniform(lo, hi - 1), rng.uniform(0, grid.shape[1] - 1)
        size = rng.uniform(s.size_min, s.size_max)
        if discs_only or rng.random() < 0.5:
            _disc(grid, x, y, size)
        else:
            _rect(grid, x, y, size, rng.uniform(s.size_min, s.size_max))


def _maze(s: MapSettings, rng) -> np.ndarray:
    """A perfect maze: cells `corridor` wide, one-pixel walls, carved by randomised depth-first search."""
    step = int(math.ceil(s.corridor)) + 1  # corridor pixels + one wall pixel
    ni, nj = max(1, (s.height - 1) // step), max(1, (s.width - 1) // step)
    H, W = ni * step + 1, nj * step + 1
    grid = np.ones((H, W), dtype=np.uint8)
    for i in range(ni):
        for j in range(nj):
            grid[i * step + 1:(i + 1) * step, j * step + 1:(j + 1) * step] = 0
    seen = np.zeros((ni, nj), dtype=bool)
    stack = [(int(rng.integers(ni)), 0)]
    seen[stack[0]] = True
    while stack:
        i, j = stack[-1]
        nbrs = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= i + di < ni and 0 <= j + dj < nj and not seen[i + di, j + dj]]
        if not nbrs:
            stack.pop()
            continue
        a, b = nbrs[int(rng.integers(len(nbrs)))]
        if a != i:  # open the wall row between (i, j) and (a, j)
            grid[max(i, a) * step, j * step + 1:(j + 1) * step] = 0
        else:
            grid[i * step + 1:(i + 1) * step, max(j, b) * step] = 0
        seen[a, b] = True
        stack.append((a, b))
    grid[1:step, 0] = 0  # entrance and exit on the two short sides
    grid[H - step:H - 1, W - 1] = 0
    return grid


def _draw(s: MapSettings, rng) -> np.ndarray:
    if s.family == "maze":
        return _maze(s, rng)
    grid = np.zeros((s.height, s.width), dtype=np.uint8)
    if s.family == "channel":
        lo = (s.height - int(round(s.channel_width))) // 2
        hi = lo + int(round(s.channel_width))
        grid[:lo] = 1
        grid[hi:] = 1
        _fill(grid, rng, s, slice(lo, hi), discs_only=True)
        grid[:lo] = 1
        grid[hi:] = 1
        return grid
    _fill(grid, rng, s, slice(0, s.height), discs_only=s.family == "porous")
    return grid


def generate_map(settings: MapSettings | dict | None = None, **options) -> np.ndarray:
    """The map of `settings` (or of `world.*` keyword options): (H, W) uint8, 1 = obstacle, with a
    free path across it (`endpoints`). Settings that give no such map are a one-line ConfigError."""
    s = settings if isinstance(settings, MapSettings) else MapSettings.from_options({**(settings or {}), **options})
    return generate_prepared(s)[0]


def generate_prepared(s: MapSettings) -> tuple[np.ndarray, ObstacleMap]:
    """`generate_map`'s grid and its `prepared` ObstacleMap (made for the check; an env with the
    default sensor in a non-periodic world can use it as it is)."""
    for stream in np.random.SeedSequence(int(s.seed)).spawn(MAX_DRAWS):
        grid = _draw(s, np.random.Generator(np.random.PCG64(stream)))
        try:
            omap = prepared(grid)
        except ConfigError:  # no place at all where a motor fits
            continue
        if endpoints(grid, omap) is not None:
            return grid, omap
    raise ConfigError(f"world: no {s.family} map with a free path across it in {MAX_DRAWS} draws of seed {s.seed} "
                      f"(porosity {s.porosity}, sizes {s.size_min}-{s.size_max}a); allowed: a larger "
                      f"world.porosity or smaller obstacles")
