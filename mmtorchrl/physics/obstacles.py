"""Obstacle repulsion (the paper's Eq. 7, repulsive) and the integrator for motors near obstacles.

Force on the motor from one obstacle pixel at centre distance r < CUTOFF:
    F = B kappa exp(-kappa (r - 2)) * (r_motor - r_pixel) / r      (repulsive)

Method near walls (documented in docs/PHYSICS.md):
1. Eq. 7 is applied per substep from the 5x5 pixels around the motor (every pixel centre closer
   than the 2.5a cut-off lies in that window).
2. The force drift per substep, mobility * F * dt, is capped at DRIFT_CAP = 0.25a. At the
   default D_t = 1.33 the drift never exceeds ~0.2a (the motor is kept >= 2a from every pixel
   centre, where one pixel gives 0.10a), so the cap never binds; it only stops explicit Euler
   from blowing up when D_t is large (lambda up to 2 means D_t up to 160, 120x the mobility).
3. Hard-core contact: after the substep the motor centre is projected out of every pixel
   sphere it overlaps (centre distance < 2a), twice. If the candidate has passed the centre of a
   pixel it overlaps (seen from the substep's start, `crossed_pixel_centre`: the projection would
   push it out on the far side of the wall), or the result still overlaps a pixel, lies in an
   obstacle pixel or leaves the map, the translation of that substep is rejected (the motor
   stays; its orientation still moves). A motor therefore never ends up inside an obstacle, and
   never produces NaN/inf.
4. Walls of any thickness: a translation longer than SEG_MIN_MOVE = 1.2a is also rejected if its
   straight segment from the substep's start passes closer than SEG_CLEARANCE = 1.9a to an
   obstacle pixel centre (`segment_blocked`). A shorter one always keeps 1.9a (its end points keep
   2a - CONTACT_TOL, so the chord keeps sqrt(1.999^2 - 0.6^2) = 1.907a), so the check would
   never reject it and is skipped: at the default D_t no substep moves that far, and no result
   changes. Pixel centres lie on the integer lattice, where no two are between 2 * 1.9a and 4a
   apart (their squared distance would be 14 or 15, not a sum of two squares): the parts of the
   free space are the same at 1.9a as at 2a - CONTACT_TOL, so a segment that keeps 1.9a joins
   two positions of one part. No accepted substep therefore passes through a wall, whatever its
   thickness, or through a gap narrower than the motor, whatever the kick.

Motors whose whole free-space path through the control step keeps more than the cut-off from
every pixel, in substeps of at most SEG_MIN_MOVE, feel exactly zero force and pass no wall, so
`channel_step` integrates them with the vectorised free-space kernel and only the others with the
per-substep loop (same noise, same result).
Two implementations of that loop: torch (any device, the reference) and numba (CPU fast path);
tests check they agree.
"""
from __future__ import annotations

import math

import numpy as np
import torch

from mmtorchrl.physics.integrators import draw_noise, free_space_path, orientation_path, wrap_angle
from mmtorchrl.physics.maps import CONTACT, CUTOFF, MapStack, ObstacleMap, connected_regions
from mmtorchrl.physics.motors import MotorParams

B_PP = 2.2974  # kT/a
KAPPA = 1.0 / 0.030  # 1/(30 nm) in units of a = 1 um
DRIFT_CAP = 0.25  # a per substep
CONTACT_TOL = 1e-3  # accepted positions keep >= CONTACT - CONTACT_TOL from every pixel centre
SEG_CLEARANCE = 1.9  # a: a translation's straight segment keeps this from every pixel centre (step 4 above)
SEG_MIN_MOVE = 1.2  # a: shorter translations keep SEG_CLEARANCE anyway and are not checked
_SEG_SPACING = 1.0  # a: sample points along a checked segment; each one's 5x5 window holds every pixel
#                     centre within SEG_CLEARANCE of the segment points within _SEG_SPACING / 2 of it
_PROJECTION_ITERS = 2

_OFFS = torch.stack(torch.meshgrid(torch.arange(-2, 3), torch.arange(-2, 3), indexing="ij"), -1).reshape(-1, 2)
_OFFS_BY_DEVICE: dict = {}


def _offsets(device) -> torch.Tensor:
    """The 5x5 window offsets on `device`, copied there once (no host transfer per substep)."""
    key = str(device)
    if key not in _OFFS_BY_DEVICE:
        _OFFS_BY_DEVICE[key] = _OFFS.to(device)
    return _OFFS_BY_DEVICE[key]


def obstacle_force_from_rel(relx: torch.Tensor, rely: torch.Tensor, occ: torch.Tensor):
    """Eq. 7 summed over pixels. rel = motor - pixel centre, (..., K); occ (..., K) bool. -> Fx, Fy (...)."""
    d = torch.sqrt(relx * relx + rely * rely).clamp(min=1e-6)
    mag = torch.where(occ & (d < CUTOFF), B_PP * KAPPA * torch.exp(-KAPPA * (d - CONTACT)) / d, torch.zeros_like(d))
    return (mag * relx).sum(-1), (mag * rely).sum(-1)


def _window(omap: ObstacleMap | MapStack, xy: torch.Tensor, index: torch.Tensor | None = None):
    """5x5 pixel window around each point: occupancy (M, 25) and rel vectors motor - pixel.
    `index` (M,): each point's map in a MapStack (None for an ObstacleMap); here and below."""
    offs = _offsets(xy.device)
    x = xy[:, 0]
    y = omap.wrap_y(xy[:, 1])
    ci = torch.floor(x + 0.5).long()
    cj = torch.floor(y + 0.5).long()
    pi = ci[:, None] + offs[:, 0]
    pj = cj[:, None] + offs[:, 1]
    Hp, Wp = omap.padded.shape[-2:]
    ii, jj = (pi + omap.pad).clamp(0, Hp - 1), (pj + omap.pad).clamp(0, Wp - 1)
    occ = (omap.padded[ii, jj] if index is None else omap.padded[index[:, None], ii, jj]).bool()
    relx = x[:, None] - pi.to(xy.dtype)
    rely = y[:, None] - pj.to(xy.dtype)
    return occ, relx, rely


def obstacle_force(omap: ObstacleMap | MapStack, xy: torch.Tensor, index: torch.Tensor | None = None) -> torch.Tensor:
    """Total Eq. 7 force (M, 2) in kT/a at positions xy (M, 2)."""
    occ, relx, rely = _window(omap, xy, index)
    fx, fy = obstacle_force_from_rel(relx, rely, occ)
    return torch.stack([fx, fy], -1)


def is_valid_position(omap: ObstacleMap | MapStack, xy: torch.Tensor, index: torch.Tensor | None = None) -> torch.Tensor:
    """In the map, not in an obstacle pixel and >= 2a - tol from every pixel centre. (M,) bool."""
    occ, relx, rely = _window(omap, xy, index)
    d2 = relx * relx + rely * rely
    lim = (CONTACT - CONTACT_TOL) ** 2
    return omap.in_bounds(xy) & ~(occ & (d2 < lim)).any(-1)


def crossed_pixel_centre(omap: ObstacleMap | MapStack, cand: torch.Tensor, start: torch.Tensor, window=None,
                         index: torch.Tensor | None = None) -> torch.Tensor:
    """(M,) bool: the candidate overlaps (centre distance < 2a) an obstacle pixel whose centre it has
    passed, seen from the substep's start: (cand - pixel) . (start - pixel) < 0. Projecting such a
    candidate out of its pixels would push it out on the far side of the wall (tunnelling), so its
    translation is rejected. A motor sliding along a wall never meets this: its start and candidate
    lie on the same side of every pixel it touches. `window`: `_window(omap, cand)` if already made."""
    occ, relx, rely = _window(omap, cand, index) if window is None else window
    sx = relx + (start[:, 0] - cand[:, 0])[:, None]
    sy = rely + (start[:, 1] - cand[:, 1])[:, None]
    return (occ & (relx * relx + rely * rely < CONTACT * CONTACT) & (relx * sx + rely * sy < 0)).any(-1)


def segment_blocked(omap: ObstacleMap | MapStack, start: torch.Tensor, end: torch.Tensor,
                    index: torch.Tensor | None = None) -> torch.Tensor:
    """(M,) bool: the straight segment start -> end (M, 2) passes closer than SEG_CLEARANCE to an
    obstacle pixel centre. The pixels come from the 5x5 windows of points every <= _SEG_SPACING
    along the segments (as many as the longest needs: one host read)."""
    d = end - start
    n = max(1, math.ceil(float(d.norm(dim=-1).max()) / _SEG_SPACING))
    t = torch.arange(n + 1, device=start.device, dtype=start.dtype) / n
    pts = start[:, None] + t[None, :, None] * d[:, None]  # (M, n+1, 2)
    occ, relx, rely = _window(omap, pts.reshape(-1, 2), None if index is None else index.repeat_interleave(n + 1))
    M = start.shape[0]
    occ, relx, rely = occ.view(M, n + 1, 25), relx.view(M, n + 1, 25), rely.view(M, n + 1, 25)
    ax = relx + (start[:, None, 0] - pts[..., 0])[..., None]  # start - pixel centre
    ay = rely + (start[:, None, 1] - pts[..., 1])[..., None]
    dx, dy = d[:, 0, None, None], d[:, 1, None, None]
    u = (-(ax * dx + ay * dy) / (dx * dx + dy * dy).clamp(min=1e-12)).clamp(0.0, 1.0)  # closest point
    qx, qy = ax + u * dx, ay + u * dy
    return (occ & (qx * qx + qy * qy < SEG_CLEARANCE * SEG_CLEARANCE)).flatten(1).any(-1)


def _project_out(omap: ObstacleMap | MapStack, xy: torch.Tensor, window=None, index=None) -> torch.Tensor:
    """`window`: `_window(omap, xy, index)` of the first iteration, if already made."""
    for i in range(_PROJECTION_ITERS):
        occ, relx, rely = window if i == 0 and window is not None else _window(omap, xy, index)
        d = torch.sqrt(relx * relx + rely * rely).clamp(min=1e-6)
        push = torch.where(occ & (d < CONTACT), (CONTACT - d) / d, torch.zeros_like(d))
        xy = xy + torch.stack([(push * relx).sum(-1), (push * rely).sum(-1)], -1)
    return xy


def obstacle_substeps_torch(pose, w, v, params: MotorParams, noise, omap: ObstacleMap | MapStack,
                            check_segments: bool = False, index: torch.Tensor | None = None):
    """Per-substep integration with Eq. 7 forces and hard-core contact (torch, any device).

    The loop runs without the segment check of step 4 (it needs a host read) and notes the motors
    that moved more than SEG_MIN_MOVE in a substep; only those are run again with it
    (`check_segments`), so no substep waits for the device. At the default D_t no motor moves
    that far."""
    theta_start, theta_end = orientation_path(pose[:, 2], w, params, noise[..., 2])
    xy = pose[:, :2].clone()
    step = (v * params.dt)[:, None]
    prop = torch.stack([step * torch.cos(theta_start), step * torch.sin(theta_start)], -1)  # (M, S, 2)
    sig = params.sigma_r
    moved_long = torch.zeros(xy.shape[0], dtype=torch.bool, device=xy.device)
    for k in range(params.n_substeps):
        drift = params.mobility * params.dt * obstacle_force(omap, xy, index)
        norm = drift.norm(dim=-1, keepdim=True)
        drift = drift * torch.clamp(DRIFT_CAP / norm.clamp(min=1e-12), max=1.0)
        cand = xy + drift + prop[:, k]
        if sig > 0:
            cand = cand + sig * noise[:, k, :2]
        window = _window(omap, cand, index)  # read by both: the crossing test and the first projection
        crossed = crossed_pixel_centre(omap, cand, xy, window)
        cand = _project_out(omap, cand, window, index)
        ok = is_valid_position(omap, cand, index) & ~crossed
        long_move = ok & ((cand - xy).square().sum(-1) > SEG_MIN_MOVE * SEG_MIN_MOVE)
        if check_segments:
            idx = torch.nonzero(long_move).squeeze(-1)
            if idx.numel():
                ok[idx] = ~segment_blocked(omap, xy[idx], cand[idx], None if index is None else index[idx])
        else:
            moved_long |= long_move
        xy = torch.where(ok[:, None], cand, xy)
    out = torch.cat([xy, wrap_angle(theta_end)[:, None]], -1)
    redo = torch.nonzero(moved_long).squeeze(-1)
    if redo.numel():
        out[redo] = obstacle_substeps_torch(pose[redo], w[redo], v[redo], params, noise[redo], omap, True,
                                            None if index is None else index[redo])
    return out


# ---------------------------------------------------------------------------------------------
# numba CPU fast path: the same arithmetic, one motor per loop iteration.
try:  # pragma: no cover - import guard
    import numba

    _HAVE_NUMBA = True
except Exception:  # pragma: no cover
    _HAVE_NUMBA = False


def set_num_threads(n: int):
    """Threads for torch's and numba's pools (the numba kernels run `prange` loops). Two trainings
    on two cores with 1 torch thread each but numba's default of one thread per core ran ~10x
    slower than alone (spinning OpenMP workers: numba's OpenMP layer shares torch's libgomp and
    launching it set torch's count back to 2), so `train.threads` sets both."""
    if _HAVE_NUMBA:  # first: launching numba's OpenMP layer resets the shared libgomp's thread count
        numba.set_num_threads(min(int(n), numba.config.NUMBA_NUM_THREADS))
    torch.set_num_threads(int(n))


if _HAVE_NUMBA:

    @numba.njit(cache=True, fastmath=False, inline="always")
    def _nb_window_push(x, y, noff, ncnt, pad, H, Wm, periodic, mode, ox=0.0, oy=0.0):
        """mode 0: force (fx, fy); mode 1: projection push; mode 2: validity (1.0 valid / 0.0);
        mode 3: crossing (1.0 when (x, y) overlaps a pixel whose centre it has passed as seen from
        the substep's start (ox, oy), see `crossed_pixel_centre`; else 0.0).

        Visits only the obstacle pixels of the 5x5 window (from the map's neighbor table)."""
        if mode == 2:
            if not (math.isfinite(x) and math.isfinite(y)):
                return 0.0, 0.0
            if not (x >= -0.5 and x < H - 0.5):
                return 0.0, 0.0
            if (not periodic) and not (y >= -0.5 and y < Wm - 0.5):
                return 0.0, 0.0
        yy = y - math.floor(y / Wm) * Wm if periodic else y
        ci = int(math.floor(x + 0.5))
        cj = int(math.floor(yy + 0.5))
        Hp, Wp = ncnt.shape
        ii = min(max(ci + pad, 0), Hp - 1)
        jj = min(max(cj + pad, 0), Wp - 1)
        ax = 0.0
        ay = 0.0
        lim = (CONTACT - CONTACT_TOL) ** 2
        for t in range(ncnt[ii, jj]):
            rx = x - (ci + noff[ii, jj, t, 0])
            ry = yy - (cj + noff[ii, jj, t, 1])
            d2 = rx * rx + ry * ry
            if mode == 2:
                if d2 < lim:
                    return 0.0, 0.0
                continue
            if mode == 3:
                if d2 < CONTACT * CONTACT and rx * (rx + ox - x) + ry * (ry + oy - y) < 0.0:
                    return 1.0, 0.0
                continue
            if mode == 0:
                if d2 < CUTOFF * CUTOFF:
                    d = max(math.sqrt(d2), 1e-6)
                    m = B_PP * KAPPA * math.exp(-KAPPA * (d - CONTACT)) / d
                    ax += m * rx
                    ay += m * ry
            elif d2 < CONTACT * CONTACT:
                d = max(math.sqrt(d2), 1e-6)
                m = (CONTACT - d) / d
                ax += m * rx
                ay += m * ry
        if mode == 2:
            return 1.0, 0.0
        if mode == 3:
            return 0.0, 0.0
        return ax, ay

    @numba.njit(cache=True, inline="always")
    def _nb_clearance(x, y, clearance, res, H, Wm, periodic):
        if not (math.isfinite(x) and math.isfinite(y)):
            return 0.0
        if not (x >= -0.5 and x < H - 0.5):
            return 0.0
        if periodic:
            y = y - math.floor(y / Wm) * Wm
        elif not (y >= -0.5 and y < Wm - 0.5):
            return 0.0
        ci = min(max(int(math.floor((x + 0.5) * res)), 0), clearance.shape[0] - 1)
        cj = min(max(int(math.floor((y + 0.5) * res)), 0), clearance.shape[1] - 1)
        return clearance[ci, cj]

    @numba.njit(cache=True)
    def _nb_segment_blocked(x0, y0, x1, y1, noff, ncnt, pad, Wm, periodic):
        """True when the segment (x0, y0) -> (x1, y1) passes closer than SEG_CLEARANCE to an obstacle
        pixel centre, see `segment_blocked` (the same sample points and windows)."""
        dx = x1 - x0
        dy = y1 - y0
        dd = max(dx * dx + dy * dy, 1e-12)
        n = max(1, int(math.ceil(math.sqrt(dx * dx + dy * dy) / _SEG_SPACING)))
        Hp, Wp = ncnt.shape
        for j in range(n + 1):
            t = j / n
            px = x0 + t * dx
            py = y0 + t * dy
            yy = py - math.floor(py / Wm) * Wm if periodic else py
            ci = int(math.floor(px + 0.5))
            cj = int(math.floor(yy + 0.5))
            ii = min(max(ci + pad, 0), Hp - 1)
            jj = min(max(cj + pad, 0), Wp - 1)
            for q in range(ncnt[ii, jj]):
                ax = x0 - (ci + noff[ii, jj, q, 0])  # start - pixel centre
                ay = (y0 - py + yy) - (cj + noff[ii, jj, q, 1])
                u = min(max(-(ax * dx + ay * dy) / dd, 0.0), 1.0)
                qx = ax + u * dx
                qy = ay + u * dy
                if qx * qx + qy * qy < SEG_CLEARANCE * SEG_CLEARANCE:
                    return True
        return False

    @numba.njit(cache=True, parallel=True)
    def _nb_channel_step(pose, prop, noise, sig_r, mob_dt, noffs, ncnts, pad, clearances, res,
                         H, Wm, periodic, index, out):
        """Whole control step per motor. The clearance grid short-cuts are exact: beyond the
        cut-off the force is zero, and a candidate whose clearance bound is >= 2a is valid.
        noffs, ncnts, clearances: the maps' tables stacked (K, ...); motor m reads map index[m]."""
        N = pose.shape[0]
        S = noise.shape[1]
        for m in numba.prange(N):
            noff = noffs[index[m]]
            ncnt = ncnts[index[m]]
            clearance = clearances[index[m]]
            x = float(pose[m, 0])
            y = float(pose[m, 1])
            for k in range(S):
                dx = 0.0
                dy = 0.0
                if _nb_clearance(x, y, clearance, res, H, Wm, periodic) <= CUTOFF:
                    fx, fy = _nb_window_push(x, y, noff, ncnt, pad, H, Wm, periodic, 0)
                    dx = mob_dt * fx
                    dy = mob_dt * fy
                    nrm = math.sqrt(dx * dx + dy * dy)
                    if nrm > DRIFT_CAP:
                        dx *= DRIFT_CAP / nrm
                        dy *= DRIFT_CAP / nrm
                cx = x + dx + prop[m, k, 0] + sig_r * noise[m, k, 0]
                cy = y + dy + prop[m, k, 1] + sig_r * noise[m, k, 1]
                if _nb_clearance(cx, cy, clearance, res, H, Wm, periodic) < CONTACT:
                    crossed, _unused = _nb_window_push(cx, cy, noff, ncnt, pad, H, Wm, periodic, 3, x, y)
                    if crossed > 0.5:  # past a pixel centre: the projection would push it out beyond the wall
                        continue
                    for _ in range(_PROJECTION_ITERS):
                        px, py = _nb_window_push(cx, cy, noff, ncnt, pad, H, Wm, periodic, 1)
                        cx += px
                        cy += py
                    ok, _unused = _nb_window_push(cx, cy, noff, ncnt, pad, H, Wm, periodic, 2)
                    if ok < 0.5:
                        continue
                mx = cx - x
                my = cy - y
                if mx * mx + my * my > SEG_MIN_MOVE * SEG_MIN_MOVE and \
                        _nb_segment_blocked(x, y, cx, cy, noff, ncnt, pad, Wm, periodic):
                    continue  # a long move whose straight path passes a wall or a gap too narrow for the motor
                x = cx
                y = cy
            out[m, 0] = x
            out[m, 1] = y

    @numba.njit(cache=True, parallel=True)
    def _nb_sensor_crop(pose, paddeds, pad, W, Wm, periodic, index, out):
        """paddeds: the padded maps stacked (K, Hp, Wp); motor m reads map index[m]."""
        N = pose.shape[0]
        Hp, Wp = paddeds.shape[1:]
        c0 = (W - 1) / 2.0
        for m in numba.prange(N):
            padded = paddeds[index[m]]
            c = math.cos(pose[m, 2])
            s = math.sin(pose[m, 2])
            y = pose[m, 1]
            if periodic:
                y = y - math.floor(y / Wm) * Wm
            x0 = pose[m, 0] + pad + 0.5
            y0 = y + pad + 0.5
            for i in range(W):
                f = c0 - i
                # row start (j = 0, r = -c0); then step by (s, -c) per column
                xr = x0 + f * c - c0 * s
                yr = y0 + f * s + c0 * c
                for j in range(W):
                    xi = min(max(int(math.floor(xr + j * s)), 0), Hp - 1)
                    yi = min(max(int(math.floor(yr - j * c)), 0), Wp - 1)
                    out[m, 0, i, j] = padded[xi, yi]


def _stacked(omap: ObstacleMap | MapStack, index: torch.Tensor | None, n: int):
    """(as_stack, each motor's map (n,) int64 numpy) for the numba kernels, which read stacked tables:
    an ObstacleMap's as a stack of one."""
    if index is None:
        return (lambda a: a[None]), np.zeros(n, dtype=np.int64)
    return (lambda a: a), index.detach().to(torch.int64).contiguous().numpy()


def channel_step_numba(pose, w, v, params: MotorParams, omap: ObstacleMap | MapStack, noise, index=None):
    """CPU fast path of `channel_step`: orientations and propulsion vectorised in torch (they do
    not depend on position), positions in one compiled loop per motor."""
    theta_start, theta_end = orientation_path(pose[:, 2], w, params, noise[..., 2])
    step = (v * params.dt)[:, None]
    prop = torch.stack([step * torch.cos(theta_start), step * torch.sin(theta_start)], -1)
    xy = torch.empty(pose.shape[0], 2, dtype=pose.dtype)
    H, Wm = omap.shape
    noff, ncnt = omap.neighbor_table()
    as_stack, maps = _stacked(omap, index, pose.shape[0])
    _nb_channel_step(
        pose.detach().contiguous().numpy(), prop.detach().numpy(), noise.detach().contiguous().numpy(),
        float(params.sigma_r), float(params.mobility * params.dt), as_stack(noff), as_stack(ncnt), int(omap.pad),
        as_stack(omap.clearance.numpy()), int(omap.res), int(H), int(Wm), bool(omap.periodic), maps, xy.numpy(),
    )
    return torch.cat([xy, wrap_angle(theta_end)[:, None]], -1)


def sensor_crop_numba(omap: ObstacleMap | MapStack, pose: torch.Tensor, W: int, index=None) -> torch.Tensor:
    out = torch.empty(pose.shape[0], 1, W, W, dtype=torch.uint8)
    as_stack, maps = _stacked(omap, index, pose.shape[0])
    _nb_sensor_crop(pose.detach().contiguous().numpy(), as_stack(omap.padded.numpy()), int(omap.pad), int(W),
                    int(omap.shape[1]), bool(omap.periodic), maps, out.numpy())
    return out


def check_index(omap: ObstacleMap | MapStack, index: torch.Tensor | None, n: int) -> None:
    """A MapStack's kernels need each motor's map (n,); an ObstacleMap's take none."""
    if isinstance(omap, MapStack) != (index is not None) or (index is not None and index.shape != (n,)):
        raise ValueError(f"a MapStack needs index (one map per motor, shape ({n},)), an ObstacleMap none; got "
                         f"{type(omap).__name__} and index {None if index is None else tuple(index.shape)}")


def use_numba(device, backend: str) -> bool:
    if backend == "numba" and not _HAVE_NUMBA:
        raise RuntimeError("backend='numba' requested but numba is not installed")
    return (backend == "numba" or backend == "auto") and _HAVE_NUMBA and torch.device(device).type == "cpu"


def channel_step(
    pose: torch.Tensor,
    w: torch.Tensor,
    v: torch.Tensor,
    params: MotorParams,
    omap: ObstacleMap | MapStack,
    noise: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
    backend: str = "auto",
    index: torch.Tensor | None = None,
) -> torch.Tensor:
    """One control step in a map, pose (N, 3) -> (N, 3); in a MapStack, motor m in map index[m]
    (each pose in its own map's frame).

    torch backend: motors whose whole free-space path keeps more than the cut-off from every
    pixel, in substeps of at most SEG_MIN_MOVE, take the vectorised free-space kernel (exact: the
    force is zero there and no substep passes a wall), the others the per-substep loop. numba
    backend (CPU, 'auto'): one compiled loop per motor with the same arithmetic and the same exact
    short-cuts.
    """
    check_index(omap, index, pose.shape[0])
    if noise is None:
        noise = draw_noise(pose.shape[0], params, generator=generator, device=pose.device, dtype=pose.dtype)
    if use_numba(pose.device, backend):
        return channel_step_numba(pose, w, v, params, omap, noise, index)
    xy_path, theta_end = free_space_path(pose, w, v, params, noise)
    moves = (xy_path[:, 1:] - xy_path[:, :-1]).square().sum(-1)
    far = (omap.clearance_at(xy_path, index) > CUTOFF).all(dim=1) & (moves <= SEG_MIN_MOVE * SEG_MIN_MOVE).all(dim=1)
    out = torch.cat([xy_path[:, -1], wrap_angle(theta_end)[:, None]], -1)
    near = torch.nonzero(~far).squeeze(-1)
    if near.numel():
        out[near] = obstacle_substeps_torch(pose[near], w[near], v[near], params, noise[near], omap,
                                            index=None if index is None else index[near])
    return out


# ---------------------------------------------------------------------------------------------
# An independent check of what the method above promises, for tests and benchmarks/soak.py.
WALL_CHECK_RES = 8  # sample points per pixel side for the parts of the free space
_POSE_ROUNDING = 1e-4  # poses are float32: ~4e-6 at coordinates ~100, far below this


def _nearest_pixel_distance(occ: torch.Tensor, pad: int, xy: torch.Tensor) -> torch.Tensor:
    """Distance from points xy (M, 2), float64, inside the map (y wrapped when periodic), to the
    nearest obstacle pixel centre of `occ` (the map padded by `pad` obstacle or wrapped pixels).
    Exact below 2.5a, since every closer pixel centre lies in the 5x5 pixels around the point;
    else some value >= 2.5a (inf when those 25 are free)."""
    ci = torch.floor(xy[:, 0] + 0.5).long()
    cj = torch.floor(xy[:, 1] + 0.5).long()
    best = torch.full((xy.shape[0],), math.inf, dtype=torch.float64)
    for di in range(-2, 3):
        for dj in range(-2, 3):
            d2 = (xy[:, 0] - (ci + di)) ** 2 + (xy[:, 1] - (cj + dj)) ** 2
            best = torch.where(occ[ci + di + pad, cj + dj + pad], torch.minimum(best, d2), best)
    return best.sqrt()


def _wall_check_geometry(omap: ObstacleMap):
    """(occupancy padded by 3 px, its pad, labels of the free space's parts), from `omap.grid`
    alone (not the kernels' padded map or clearance grid). Part labels: `connected_regions` of
    the points, WALL_CHECK_RES per pixel side, at least 2a - CONTACT_TOL - rounding - half a cell
    diagonal from every pixel centre. Every point a motor may occupy has its cell's sample point
    in there, and a continuous path through such points crosses only neighbouring cells, so a
    motor that moves without passing through a wall never changes part; one that jumps through a
    wall, or through a gap too narrow for it, does. (`ObstacleMap.regions` cannot serve: it labels
    only cells where a motor fits everywhere, 0 next to a wall.)"""
    if omap._wall_check is None:
        grid = omap.grid.cpu().numpy().astype(bool)
        H, W = grid.shape
        pad = 3
        occ = np.pad(grid, ((pad, pad), (0, 0)), constant_values=True)
        occ = np.pad(occ, ((0, 0), (pad, pad)), mode="wrap") if omap.periodic else \
            np.pad(occ, ((0, 0), (pad, pad)), constant_values=True)
        occ = torch.from_numpy(occ)
        s = WALL_CHECK_RES
        qx = (torch.arange(H * s, dtype=torch.float64) + 0.5) / s - 0.5
        qy = (torch.arange(W * s, dtype=torch.float64) + 0.5) / s - 0.5
        q = torch.stack(torch.meshgrid(qx, qy, indexing="ij"), -1).reshape(-1, 2)
        limit = CONTACT - CONTACT_TOL - _POSE_ROUNDING - math.sqrt(0.5) / s
        free = (_nearest_pixel_distance(occ, pad, q) >= limit).reshape(H * s, W * s).numpy()
        omap._wall_check = (occ, pad, torch.from_numpy(connected_regions(free, omap.periodic)))
    return omap._wall_check


def _in_map(omap: ObstacleMap, xy: torch.Tensor):
    """(inside the map (M,) bool, xy with y wrapped into the map when periodic and 0 outside)."""
    H, W = omap.grid.shape
    y = torch.remainder(xy[:, 1] + 0.5, W) - 0.5 if omap.periodic else xy[:, 1]
    ok = (xy[:, 0] >= -0.5) & (xy[:, 0] < H - 0.5) & (y >= -0.5) & (y < W - 0.5)
    return ok, torch.where(ok[:, None], torch.stack([xy[:, 0], y], -1), torch.zeros_like(xy))


def _part_at(omap: ObstacleMap, xy: torch.Tensor) -> torch.Tensor:
    """Part label (see `_wall_check_geometry`) of points xy (M, 2) float64; 0 outside the map."""
    labels = _wall_check_geometry(omap)[2]
    ok, xy = _in_map(omap, xy)
    s = WALL_CHECK_RES
    ci = torch.floor((xy[:, 0] + 0.5) * s).long().clamp(0, labels.shape[0] - 1)
    cj = torch.floor((xy[:, 1] + 0.5) * s).long().clamp(0, labels.shape[1] - 1)
    return torch.where(ok, labels[ci, cj], torch.zeros_like(ci, dtype=labels.dtype))


def wall_violations(omap: ObstacleMap | MapStack, pose: torch.Tensor, before: torch.Tensor | None = None,
                    values=(), index: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Which motors break the hard-core method's promises, as (N,) bool masks (`.sum()` counts them):

    inside_obstacle: the motor (a disc of radius a) overlaps an obstacle pixel's sphere, i.e. its
        centre is closer than 2a - CONTACT_TOL (what `is_valid_position` accepts) minus 1e-4 (float32
        rounding) to an obstacle pixel centre, the obstacle around a finite map's edge included.
    beyond_wall: the motor is outside the map (a finite map's edge, or a channel's walls), or, given
        `before` (N, 3) (the poses at the start of the control step or episode), in another part of
        the free space than there: it has passed through a wall or a gap too narrow for it.
    non_finite: NaN or inf in the pose or in that motor's row of any of `values` (tensors with
        leading dimension N: reward, observations).

    Computed from `omap.grid` with its own geometry (not the kernels' lookups). A motor outside
    the map is counted only as beyond_wall, one whose pose is not finite only as non_finite.
    In a MapStack, motor m is checked in its map index[m] (its pose in that map's frame)."""
    if isinstance(omap, MapStack):
        check_index(omap, index, pose.shape[0])
        pose, index = pose.detach().cpu(), index.cpu()
        out = {k: torch.zeros(pose.shape[0], dtype=torch.bool) for k in ("inside_obstacle", "beyond_wall", "non_finite")}
        for k, one in enumerate(omap.maps):
            rows = torch.nonzero(index == k).squeeze(-1)
            if rows.numel():
                sub = wall_violations(one, pose[rows], None if before is None else before.detach().cpu()[rows],
                                      [v.detach().cpu()[rows] for v in values])
                for key, mask in sub.items():
                    out[key][rows] = mask
        return out
    x = pose.detach().to("cpu", torch.float64)
    n = x.shape[0]
    finite_pose = torch.isfinite(x).all(-1)
    finite = finite_pose.clone()
    for v in values:
        finite &= torch.isfinite(v.detach().cpu().reshape(n, -1)).all(-1)
    xy = torch.where(finite_pose[:, None], x[:, :2], torch.zeros_like(x[:, :2]))
    ok, xy_in = _in_map(omap, xy)
    ok &= finite_pose
    occ, pad, _ = _wall_check_geometry(omap)
    inside = ok & (_nearest_pixel_distance(occ, pad, xy_in) < CONTACT - CONTACT_TOL - _POSE_ROUNDING)
    beyond = finite_pose & ~ok
    if before is not None:
        b = before.detach().to("cpu", torch.float64)[:, :2]
        finite_b = torch.isfinite(b).all(-1)
        part_b = _part_at(omap, torch.where(finite_b[:, None], b, torch.zeros_like(b))) * finite_b
        part = _part_at(omap, xy)
        beyond |= ok & (part > 0) & (part_b > 0) & (part != part_b)
    return dict(inside_obstacle=inside, beyond_wall=beyond, non_finite=~finite)
