"""Obstacle maps: the paper's square and cross channels (docs/PHYSICS.md#worlds), user maps from
PNG/NPY files, and the precomputed lookups the kernels use.

Convention: map[i, j] = 1 is an obstacle pixel centred at (x, y) = (i, j); pixel size 1a;
x runs across a channel (first index), y along it (second index). Outside the map is obstacle,
except along y in a periodic map, which repeats with period W (its number of columns).
"""
from __future__ import annotations

import dataclasses
import math
import os
import warnings
from dataclasses import dataclass

import numpy as np
import torch

from mmtorchrl.errors import ConfigError, shown

CONTACT = 2.0  # centre-to-centre distance at which motor (radius a) touches a pixel sphere (radius a)
CUTOFF = 2.5  # Eq. 7 force cut-off (exp(-16) beyond)
CLEARANCE_CAP = 3.5  # clearance grid saturates here: only "is it > CUTOFF / >= CONTACT" is ever asked

_CROSS_SHAPE = np.array(
    [[int(c) for c in row] for row in
     ["1100000011", "1110000111", "0111111110"] + ["0011111100"] * 4 + ["0111111110", "1110000111", "1100000011"]],
    dtype=np.uint8,
)


def square_channel(periodic: bool = False) -> np.ndarray:
    """The paper's square channel: 29 px wide, 9x9 squares in three zig-zag lanes, period 32 along y.

    Finite: 109 px long with 2-px end walls. Periodic: one 32-px period (columns as in the
    finite channel modulo 32), meant to be tiled along y.
    """
    length = 32 if periodic else 109
    m = np.zeros((29, length), dtype=np.uint8)
    m[0:2, :] = 1
    m[27:29, :] = 1
    for start in range(2, length, 32):
        m[2:11, start:start + 9] = 1  # top lane rows 2-10
        m[18:27, start:start + 9] = 1  # bottom lane rows 18-26
    for start in range(18, length, 32):
        m[10:19, start:start + 9] = 1  # middle lane rows 10-18
    if not periodic:
        m[:, 0:2] = 1
        m[:, length - 2:] = 1
    return m


def cross_channel(periodic: bool = False) -> np.ndarray:
    """The paper's cross channel: 32 px wide, 10x10 concave shapes in three lanes, period 36 along y.

    Finite: 122 px long (4 top shapes) with 2-px end walls. Periodic: one 36-px period.
    """
    length = 36 if periodic else 122
    m = np.zeros((32, length), dtype=np.uint8)
    m[0:2, :] = 1
    m[30:32, :] = 1

    def stamp(r0, c0):
        w = min(10, length - c0)
        if w > 0:
            m[r0:r0 + 10, c0:c0 + w] |= _CROSS_SHAPE[:, :w]

    for start in range(2, length, 36):
        stamp(2, start)  # top lane rows 2-11
        stamp(20, start)  # bottom lane rows 20-29
    for start in range(20, length, 36):
        stamp(10, start)  # middle lane rows 10-19
    if not periodic:
        m[:, 0:2] = 1
        m[:, length - 2:] = 1
    return m


def load_map(path: str) -> np.ndarray:
    """Binary map from a .npy or .png file (nonzero = obstacle), validated. A .npy file is read without
    unpickling (allow_pickle=False): an object array is refused, never loaded."""
    if not os.path.isfile(path):
        raise ConfigError(f"world: map file {shown(path)} not found (expected a .png or .npy file, or one of "
                          "free_space, square_channel, cross_channel)")
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".png", ".npy"):
        raise ConfigError(f"world: map file {shown(path)} has unsupported extension {shown(ext)}; allowed: .png, .npy")
    what = "a PNG image" if ext == ".png" else "a NumPy array (numpy.save)"
    if os.path.getsize(path) == 0:
        raise ConfigError(f"world: map file {shown(path)} is empty (0 bytes); expected {what}, nonzero = obstacle")
    with open(path, "rb") as f:
        head = f.read(8)
    if not head.startswith(b"\x89PNG\r\n\x1a\n" if ext == ".png" else b"\x93NUMPY"):
        raise ConfigError(f"world: map file {shown(path)} is not {what}: its first bytes {head!r} are not that "
                          f"format's signature")
    try:
        if ext == ".npy":
            arr = np.load(path, allow_pickle=False)
        else:
            from PIL import Image

            with Image.open(path) as img:
                arr = np.asarray(img.convert("L"))  # decodes the whole image: a truncated file fails here
    except ValueError as exc:
        if "allow_pickle" not in str(exc):
            raise ConfigError(f"world: map file {shown(path)} could not be read (ValueError: {_first_line(exc)})") from None
        raise ConfigError(f"world: map file {shown(path)} holds Python objects (an object array), which are not "
                          f"unpickled; expected a numeric 2-D array, nonzero = obstacle") from None
    except Exception as exc:  # a corrupt or truncated file
        raise ConfigError(f"world: map file {shown(path)} could not be read ({type(exc).__name__}: "
                          f"{_first_line(exc)})") from None
    return validate_map(arr, name=path)


def _first_line(exc: Exception, limit: int = 120) -> str:
    text = (str(exc).splitlines() or [""])[0]
    return text if len(text) <= limit else text[:limit] + "..."


def validate_map(arr, name: str = "map") -> np.ndarray:
    """The binary uint8 grid (1 = obstacle) of a 2-D array of real numbers or bools, or a ConfigError."""
    arr = np.asarray(arr)
    if arr.ndim != 2 or min(arr.shape) < 1:
        raise ConfigError(f"world: map {shown(name)} must be a 2-D array (H, W), got shape {arr.shape}")
    if arr.dtype.kind not in "buif":  # bool, integers, floats; not complex, strings or objects
        raise ConfigError(f"world: map {shown(name)} must hold real numbers or bools (nonzero = obstacle), "
                          f"got dtype {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"world: map {shown(name)} contains NaN or inf")
    return (arr != 0).astype(np.uint8)


class _Lookups:
    """The cell lookups shared by ObstacleMap and MapStack (`grid`'s last two dimensions are the map's
    H, W; `index`: each point's map in a stack, None for a single map)."""

    @property
    def shape(self):
        return tuple(self.grid.shape[-2:])

    def wrap_y(self, y: torch.Tensor) -> torch.Tensor:
        return torch.remainder(y, self.shape[1]) if self.periodic else y

    def in_bounds(self, xy: torch.Tensor) -> torch.Tensor:
        H, W = self.shape
        ok = (xy[..., 0] >= -0.5) & (xy[..., 0] < H - 0.5)
        if not self.periodic:
            ok = ok & (xy[..., 1] >= -0.5) & (xy[..., 1] < W - 0.5)
        return ok & torch.isfinite(xy).all(-1)

    def _cell_lookup(self, grid: torch.Tensor, xy: torch.Tensor, index: torch.Tensor | None = None) -> torch.Tensor:
        """grid (H*s, W*s), or (K, H*s, W*s) with `index` (M,) for points xy (M, ..., 2), read at the
        cells of the points; 0 outside the map."""
        H, W = self.shape
        s = self.res
        x = xy[..., 0]
        y = self.wrap_y(xy[..., 1])
        ci = torch.floor((x + 0.5) * s).clamp(0, H * s - 1).long()
        cj = torch.floor((y + 0.5) * s).clamp(0, W * s - 1).long()
        c = grid[ci, cj] if index is None else grid[index.view(index.shape + (1,) * (ci.dim() - 1)), ci, cj]
        return torch.where(self.in_bounds(xy), c, torch.zeros_like(c))

    def clearance_at(self, xy: torch.Tensor, index: torch.Tensor | None = None) -> torch.Tensor:
        """Clearance lower bound at points xy (..., 2); 0 outside the map."""
        return self._cell_lookup(self.clearance, xy, index)

    def region_at(self, xy: torch.Tensor, index: torch.Tensor | None = None) -> torch.Tensor:
        """Connected region (see `regions`) of points xy (..., 2); 0 where a motor does not fit."""
        return self._cell_lookup(self.regions, xy, index)


@dataclass
class ObstacleMap(_Lookups):
    """A map prepared for the kernels.

    grid:      (H, W) uint8 on `device`, the map itself (env.obstacle_map).
    padded:    (H + 2p, W + 2p) uint8: obstacles (1) outside the map, or the wrapped map along y
               when periodic; p = pad is enough for the 5x5 force window and the sensor crop.
    clearance: (H*s, W*s) float, a lower bound of the distance from any point of each 1/s-sized
               cell to the nearest obstacle pixel centre, capped at CLEARANCE_CAP.
    regions:   (H*s, W*s) int32, the connected regions of the cells where a motor fits everywhere
               (clearance >= CONTACT), 1 the largest, then by size; 0 where it does not fit. A
               motor cannot cross from one region to another; starts and targets are drawn in
               region 1 (`sample_start_goal`).
    """

    grid: torch.Tensor
    padded: torch.Tensor
    pad: int
    periodic: bool
    clearance: torch.Tensor
    res: int
    regions: torch.Tensor
    _neighbors: tuple | None = None
    _free_points: dict | None = None
    _wall_check: tuple | None = None  # `obstacles.wall_violations`' own geometry, made once

    def to(self, device) -> "ObstacleMap":
        return ObstacleMap(self.grid.to(device), self.padded.to(device), self.pad, self.periodic,
                           self.clearance.to(device), self.res, self.regions.to(device), self._neighbors)

    def neighbor_table(self):
        """For every padded cell, the offsets of the obstacle pixels in its 5x5 window (every
        pixel closer than the cut-off to a point of the cell lies there): int8 (Hp, Wp, 25, 2)
        and counts int8 (Hp, Wp). Numpy, for the numba kernels; computed once."""
        if self._neighbors is None:
            occ = self.padded.cpu().numpy().astype(bool)
            Hp, Wp = occ.shape
            off = np.zeros((Hp, Wp, 25, 2), dtype=np.int8)
            cnt = np.zeros((Hp, Wp), dtype=np.int8)
            padded_occ = np.pad(occ, 2, constant_values=True)
            for di in range(-2, 3):
                for dj in range(-2, 3):
                    hit = padded_occ[2 + di:2 + di + Hp, 2 + dj:2 + dj + Wp]
                    ii, jj = np.nonzero(hit)
                    k = cnt[ii, jj]
                    off[ii, jj, k, 0] = di
                    off[ii, jj, k, 1] = dj
                    cnt[ii, jj] += 1
            self._neighbors = (off, cnt)
        return self._neighbors

    @property
    def num_regions(self) -> int:
        return int(self.regions.max())

    def span(self, region: int = 1) -> tuple[float, torch.Tensor]:
        """The largest distance between two start points (`free_points(CONTACT, region)`) of a region,
        within 0.1% (the farthest pair among the extreme points along 64 directions), and that pair (2, 2)."""
        pts = self.free_points(CONTACT, region=region)
        if len(pts) < 2:
            return 0.0, pts[[0, 0]] if len(pts) else pts
        angle = torch.arange(64, device=pts.device) * (math.pi / 64)
        proj = pts @ torch.stack([torch.cos(angle), torch.sin(angle)])  # (K, 64)
        ends = torch.cat([pts[proj.argmax(0)], pts[proj.argmin(0)]])
        d = torch.cdist(ends, ends)
        i, j = divmod(int(d.argmax()), len(ends))
        return float(d[i, j]), ends[[i, j]]

    def free_points(self, min_clearance: float = CONTACT, region: int | None = None) -> torch.Tensor:
        """Centres of clearance cells whose every point has clearance >= min_clearance, (K, 2); with
        `region`, only those of that connected region.

        Cached per threshold and region (resets call it often)."""
        if self._free_points is None:
            self._free_points = {}
        key = (min_clearance, region)
        if key not in self._free_points:
            s = self.res
            ok = self.clearance >= min_clearance + 0.5 / s * math.sqrt(2.0)
            if region is not None:
                ok = ok & (self.regions == region)
            idx = torch.nonzero(ok)
            self._free_points[key] = (idx.to(torch.float32) + 0.5) / s - 0.5
        return self._free_points[key]


@dataclass
class MapStack(_Lookups):
    """K prepared maps of one shape for a batch of motors that each live in their own map: the
    kernels take `index` (M,), each motor's map, and read its lookups there, with the pose in that
    map's own frame. A motor reads nothing of another map (its lookups are clamped to its own
    padded map, whose border is obstacle), so its physics and sensor are those of its map alone.

    maps:   the K ObstacleMaps; their tensors are views of the stacked ones below.
    grid, padded, clearance, regions: ObstacleMap's, stacked along a leading dimension K.
    """

    maps: tuple
    grid: torch.Tensor
    padded: torch.Tensor
    pad: int
    periodic: bool
    clearance: torch.Tensor
    res: int
    regions: torch.Tensor
    _neighbors: tuple | None = None
    _free_points: dict | None = None

    @classmethod
    def from_maps(cls, maps) -> "MapStack":
        maps = list(maps)
        first = maps[0]
        for m in maps[1:]:
            if (m.shape, m.pad, m.periodic, m.res) != (first.shape, first.pad, first.periodic, first.res):
                raise ValueError(f"MapStack: maps differ in shape, pad, periodicity or resolution: "
                                 f"{first.shape} and {m.shape}")
        stacked = {f: torch.stack([getattr(m, f) for m in maps]) for f in ("grid", "padded", "clearance", "regions")}
        views = tuple(dataclasses.replace(m, **{f: t[k] for f, t in stacked.items()}) for k, m in enumerate(maps))
        return cls(views, pad=first.pad, periodic=first.periodic, res=first.res, **stacked)

    def __len__(self) -> int:
        return len(self.maps)

    def map_of(self, n: int, device=None) -> torch.Tensor:
        """The map of each of n motors, (n,) int64: motor i lives in map i % K."""
        return torch.arange(n, device=device) % len(self.maps)

    def to(self, device) -> "MapStack":
        return MapStack.from_maps(m.to(device) for m in self.maps)

    def neighbor_table(self):
        """The maps' `ObstacleMap.neighbor_table`s stacked: int8 (K, Hp, Wp, 25, 2) and (K, Hp, Wp)."""
        if self._neighbors is None:
            tables = [m.neighbor_table() for m in self.maps]
            self._neighbors = (np.stack([t[0] for t in tables]), np.stack([t[1] for t in tables]))
        return self._neighbors

    def free_point_table(self, min_clearance: float = CONTACT, region: int | None = None):
        """Every map's `free_points`, concatenated (P, 2), and where each map's begin (K,) and how many (K,)."""
        if self._free_points is None:
            self._free_points = {}
        key = (min_clearance, region)
        if key not in self._free_points:
            pts = [m.free_points(min_clearance, region=region) for m in self.maps]
            count = torch.tensor([len(p) for p in pts], device=self.grid.device)
            self._free_points[key] = (torch.cat(pts), torch.cumsum(count, 0) - count, count)
        return self._free_points[key]


def pad_grid(g: torch.Tensor, periodic: bool, pad: int) -> torch.Tensor:
    """(H, W) uint8 map -> (H + 2 pad, W + 2 pad): obstacles outside it, or along y the map's wrapped
    copies when periodic."""
    H, W = g.shape
    padded = torch.ones(H + 2 * pad, W + 2 * pad, dtype=torch.uint8, device=g.device)
    if periodic:
        reps = int(math.ceil(pad / W))
        tiled = torch.cat([g] * (2 * reps + 1), dim=1)
        c0 = reps * W - pad
        padded[pad:pad + H, :] = tiled[:, c0:c0 + W + 2 * pad]
    else:
        padded[pad:pad + H, pad:pad + W] = g
    return padded


def prepare_map(grid, periodic: bool = False, sensor_size: int = 30, res: int = 4, device="cpu") -> ObstacleMap:
    """Precompute padding and the clearance grid for a binary map (numpy or tensor)."""
    g = torch.as_tensor(np.asarray(grid), dtype=torch.uint8)
    H, W = g.shape
    # Sensor samples lie within (W-1)/2 * sqrt(2) of the motor; the force window within 2 (+rounding).
    pad = max(4, int(math.ceil((sensor_size - 1) / 2 * math.sqrt(2.0))) + 2)
    padded = pad_grid(g, periodic, pad)
    clearance = _clearance_grid(padded, pad, H, W, res)
    if not bool((clearance >= CONTACT + 0.5 / res * math.sqrt(2.0)).any()):
        raise ConfigError("world: map has no free space where a motor (radius 1a) fits: "
                          "it needs a point at least 2a from every obstacle pixel centre")
    regions = torch.from_numpy(connected_regions((clearance >= CONTACT).numpy(), periodic))
    share = float((regions == 1).sum()) / float((regions > 0).sum())
    if int(regions.max()) > 1 and share < 0.995:  # slivers between pixels are not worth a warning
        warnings.warn(f"world: the map's free space is split into {int(regions.max())} regions that a motor "
                      f"cannot cross between; starts and targets are drawn in the largest "
                      f"({100 * share:.0f}% of the free area)", stacklevel=2)
    return ObstacleMap(g.to(device), padded.to(device), pad, periodic, clearance.to(device), res, regions.to(device))


def connected_regions(free: np.ndarray, periodic: bool = False) -> np.ndarray:
    """Labels (H, W) int32 of the 8-connected regions of a boolean grid, 1 the largest then by size
    (ties by first cell in row-major order), 0 where not free; axis 1 wraps when `periodic`.

    Union-find over the runs of free cells in each row: a run joins the runs of the row above that
    it touches, diagonals included. Python over runs, not cells: a few ms for the channels."""
    H, W = free.shape
    parent: list[int] = []

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def union(a, b):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)

    rows = []
    for i in range(H):
        d = np.diff(np.concatenate([[0], free[i].astype(np.int8), [0]]))
        cur = []
        for s, e in zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()):
            parent.append(len(parent))
            cur.append((s, e, len(parent) - 1))
        if periodic and len(cur) > 1 and cur[0][0] == 0 and cur[-1][1] == W - 1:
            union(cur[0][2], cur[-1][2])  # one run across the wrap
        if rows and rows[-1] and cur:
            prev, p, q = rows[-1], 0, 0
            while p < len(prev) and q < len(cur):
                (a0, a1, ia), (b0, b1, ib) = prev[p], cur[q]
                if b0 <= a1 + 1 and a0 <= b1 + 1:
                    union(ia, ib)
                p, q = p + (a1 <= b1), q + (b1 <= a1)  # drop the run that ends first (both if level)
            if periodic:  # diagonal neighbours across the wrap
                if prev[-1][1] == W - 1 and cur[0][0] == 0:
                    union(prev[-1][2], cur[0][2])
                if cur[-1][1] == W - 1 and prev[0][0] == 0:
                    union(cur[-1][2], prev[0][2])
        rows.append(cur)
    roots = [find(k) for k in range(len(parent))]
    size: dict[int, int] = {}
    for cur in rows:
        for s, e, k in cur:
            size[roots[k]] = size.get(roots[k], 0) + e - s + 1
    label = {r: n + 1 for n, r in enumerate(sorted(size, key=lambda r: (-size[r], r)))}
    out = np.zeros((H, W), dtype=np.int32)
    for i, cur in enumerate(rows):
        for s, e, k in cur:
            out[i, s:e + 1] = label[roots[k]]
    return out


def _clearance_grid(padded: torch.Tensor, pad: int, H: int, W: int, res: int) -> torch.Tensor:
    """Distance from each fine-cell centre to the nearest obstacle pixel centre, minus the fine
    cell's half-diagonal (so it bounds every point of the cell), capped at CLEARANCE_CAP.

    Only pixels within +-4 of the containing pixel are examined: they include every obstacle
    pixel closer than 3.5 (= CLEARANCE_CAP) to the cell centre.
    """
    s = res
    k = torch.arange(H * s, dtype=torch.float32)
    l = torch.arange(W * s, dtype=torch.float32)
    qx = (k + 0.5) / s - 0.5  # fine-cell centre coordinates
    qy = (l + 0.5) / s - 0.5
    pi = torch.floor(qx + 0.5).long()  # containing pixel
    pj = torch.floor(qy + 0.5).long()
    best = torch.full((H * s, W * s), CLEARANCE_CAP + 1.0)
    r = 4
    for di in range(-r, r + 1):
        ii = pi + di
        dx2 = (ii.float() - qx) ** 2
        rows = padded[ii + pad]  # (H*s, W+2p)
        for dj in range(-r, r + 1):
            jj = pj + dj
            occ = rows[:, jj + pad].bool()  # (H*s, W*s)
            d = torch.sqrt(dx2[:, None] + ((jj.float() - qy) ** 2)[None, :])
            best = torch.where(occ, torch.minimum(best, d), best)
    return (best - 0.5 / s * math.sqrt(2.0)).clamp(min=0.0, max=CLEARANCE_CAP)
