"""The geodesic planner: a distance field over the pixels where a motor fits, and waypoints down its shortest path (reads the whole map)."""
from __future__ import annotations

import math

import torch

from mmtorchrl.controllers.params import BaselineParams
from mmtorchrl.physics.maps import CONTACT

_FIELD_CACHE: dict = {}
_FIELD_CACHE_SIZE = 1024  # fields kept (one per goal; ~60 kB each in the test channels)


class GeodesicPlanner:
    """Geodesic distance fields to goals over a map's free pixel grid, and waypoints on them.

    Nodes are pixel centres (i, j) with clearance >= 2a (a motor fits); edges join 8-neighbours
    (diagonals only where both side pixels are free, so no corner is cut); an edge costs its
    length times the mean of (1 + wall_penalty * max(0, 3.5 - clearance)) at its ends. Fields
    are computed on the device by vectorised Bellman-Ford relaxation and cached per (map, goal)
    across planners (every policy evaluated on one map shares them). A
    periodic map is unrolled along y over the span the motors and goals need.
    """

    _N8 = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))

    def __init__(self, omap, params: BaselineParams):
        self.omap = omap
        self.params = params
        g = omap.grid
        self._map_key = (hash(g.cpu().numpy().tobytes()), tuple(g.shape), omap.periodic, str(g.device))
        self._spans: dict = {}

    def _grid(self, y_lo: int, y_hi: int):
        H = self.omap.shape[0]
        dev = self.omap.grid.device
        ii = torch.arange(H, device=dev, dtype=torch.float32)
        jj = torch.arange(y_lo, y_hi + 1, device=dev, dtype=torch.float32)
        pts = torch.stack(torch.broadcast_tensors(ii[:, None], jj[None, :]), -1)
        clear = self.omap.clearance_at(pts)
        return pts, clear

    def _span(self, goal: tuple, ys: torch.Tensor):
        """Columns the field covers: the map, or for a periodic map an unrolled span around the
        motors and the goal, kept until a motor leaves it."""
        W = self.omap.shape[1]
        if not self.omap.periodic:
            return 0, W - 1
        lo, hi = float(ys.min()), float(ys.max())
        old = self._spans.get(goal)
        if old is not None and old[0] + W <= lo and hi <= old[1] - W:
            return old
        span = int(math.floor(min(lo, goal[1]))) - 4 * W, int(math.ceil(max(hi, goal[1]))) + 4 * W
        self._spans[goal] = span
        return span

    def field(self, goal: tuple, y_lo: int, y_hi: int):
        key = (self._map_key, goal, y_lo, y_hi, self.params.wall_penalty, self.params.lookahead)
        if key in _FIELD_CACHE:
            return _FIELD_CACHE[key]
        pts, clear = self._grid(y_lo, y_hi)
        free = clear >= CONTACT
        H, L = free.shape
        cost = 1.0 + self.params.wall_penalty * (3.5 - clear).clamp(min=0)
        g = torch.tensor(goal, device=pts.device, dtype=pts.dtype)
        dist_goal = (pts - g).norm(dim=-1)
        inf = torch.tensor(float("inf"), device=pts.device)
        seed = free & (dist_goal < 1.5)
        if not bool(seed.any()):  # goal not reachable at pixel resolution: seed the nearest free pixel
            d = torch.where(free, dist_goal, inf)
            seed = d == d.min()
        D = torch.where(seed, dist_goal, inf)

        def shift(t, di, dj, fill):
            out = torch.full_like(t, fill)
            src = t[max(di, 0):H + min(di, 0), max(dj, 0):L + min(dj, 0)]
            out[max(-di, 0):H + min(-di, 0), max(-dj, 0):L + min(-dj, 0)] = src
            return out  # out[i, j] = t[i + di, j + dj]

        edges = []
        for di, dj in self._N8:
            ok = free & shift(free, di, dj, False)
            if di and dj:
                ok = ok & shift(free, di, 0, False) & shift(free, 0, dj, False)
            w = math.hypot(di, dj) * 0.5 * (cost + shift(cost, di, dj, 1.0))
            edges.append((di, dj, torch.where(ok, w, inf)))
        # Bellman-Ford relaxation on a padded buffer (views, no per-iteration allocation)
        P = torch.full((H + 2, L + 2), float("inf"), device=D.device)
        P[1:-1, 1:-1] = D
        new, tmp = D.clone(), torch.empty_like(D)
        for it in range(4 * (H + L) + 100):
            for di, dj, w in edges:
                torch.add(P[1 + di:1 + di + H, 1 + dj:1 + dj + L], w, out=tmp)
                torch.minimum(new, tmp, out=new)
            if it % 32 == 31 and torch.equal(new, P[1:-1, 1:-1]):
                break
            P[1:-1, 1:-1] = new
        D = new
        # successor of every node: its best neighbour (itself at the goal); then `lookahead` hops
        flat = torch.arange(H * L, device=D.device).reshape(H, L)
        best, succ = torch.full_like(D, float("inf")), flat.clone()
        for di, dj, w in edges:
            nb = shift(D, di, dj, float("inf"))
            better = (nb + w < best) & (nb < D)
            best = torch.where(better, nb + w, best)
            succ = torch.where(better, shift(flat, di, dj, 0), succ)
        succ = succ.reshape(-1)
        ahead = flat.reshape(-1)
        for _ in range(self.params.lookahead):
            ahead = succ[ahead]
        out = dict(D=D.reshape(-1), ahead=ahead, succ=succ, pts=pts.reshape(-1, 2), H=H, L=L, y_lo=y_lo,
                   goal=g)
        if len(_FIELD_CACHE) >= _FIELD_CACHE_SIZE:  # drop the oldest: a training batch of 64+ envs keeps
            _FIELD_CACHE.pop(next(iter(_FIELD_CACHE)))  # its live goals' fields (a full clear would thrash)
        _FIELD_CACHE[key] = out
        return out

    def waypoints(self, xy: torch.Tensor, goal: torch.Tensor):
        """Waypoints (N, 2) for motors at xy (N, 2) heading to goals (N, 2): the pixel `lookahead`
        hops down the shortest path from the best pixel next to the motor, or the goal itself once
        it is within the lookahead; and the geodesic distance to go (N,)."""
        out = goal.clone()
        to_go = torch.zeros(xy.shape[0], device=xy.device, dtype=xy.dtype)
        uniq, inv = torch.unique(goal, dim=0, return_inverse=True)
        for k in range(uniq.shape[0]):  # one field per distinct goal (evaluation batches share one)
            sel = torch.nonzero(inv == k).squeeze(-1)
            g = tuple(float(v) for v in uniq[k].tolist())
            p = xy[sel]
            f = self.field(g, *self._span(g, p[:, 1]))
            best_score, best_idx = self._entry(f, p)
            wp = f["pts"][f["ahead"][best_idx]]
            near = ~torch.isfinite(best_score) | (f["D"][best_idx] <= self.params.lookahead + 1.0)
            out[sel] = torch.where(near[:, None], goal[sel], wp)
            to_go[sel] = torch.where(torch.isfinite(best_score), best_score, (goal[sel] - p).norm(dim=-1))
        return out, to_go

    @staticmethod
    def _entry(f: dict, p: torch.Tensor):
        """Where motors at p (M, 2) enter field f: of the 3 x 3 pixels around each, the one with the least
        distance to go plus the step to it; returns (that sum (M,), the pixel's index in f (M,))."""
        ci = torch.floor(p[:, 0] + 0.5).long()
        cj = torch.floor(p[:, 1] + 0.5).long() - f["y_lo"]
        best_score = torch.full((p.shape[0],), float("inf"), device=p.device)
        best_idx = torch.zeros(p.shape[0], dtype=torch.long, device=p.device)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                i = (ci + di).clamp(0, f["H"] - 1)
                j = (cj + dj).clamp(0, f["L"] - 1)
                idx = i * f["L"] + j
                score = f["D"][idx] + (f["pts"][idx] - p).norm(dim=-1)
                better = score < best_score
                best_score = torch.where(better, score, best_score)
                best_idx = torch.where(better, idx, best_idx)
        return best_score, best_idx

    def path(self, xy: torch.Tensor, goal: torch.Tensor) -> torch.Tensor | None:
        """The pixel centres (K, 2) of the shortest path a motor at xy (2,) follows to goal (2,) in its
        cached field, from the pixel it enters at to the goal's; None where it has no finite way."""
        g = tuple(float(v) for v in goal.tolist())
        f = self.field(g, *self._span(g, xy[None, 1]))
        score, idx = self._entry(f, xy[None])
        if not bool(torch.isfinite(score).all()):
            return None
        chain = [int(idx)]
        while len(chain) <= f["H"] * f["L"]:
            nxt = int(f["succ"][chain[-1]])
            if nxt == chain[-1]:
                break
            chain.append(nxt)
        return f["pts"][torch.tensor(chain, device=f["pts"].device)]
