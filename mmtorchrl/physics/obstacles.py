"""Obstacle repulsion (SPEC Eq. 7) and the integrator for motors near obstacles.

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
   never produces NaN/inf. Tunnelling through an obstacle would need a single substep
   displacement that lands clear of the wall's far side: > 4a beyond contact for a one-pixel
   line (the 2a exclusion on both sides), > 5a for the channels' two-pixel walls: at lambda = 2
   (sigma = 0.57a per axis) a > 7-sigma event.

Motors whose whole free-space path through the control step keeps more than the cut-off from
every pixel feel exactly zero force, so `channel_step` integrates them with the vectorised
free-space kernel and only the others with the per-substep loop (same noise, same result).
Two implementations of that loop: torch (any device, the reference) and numba (CPU fast path);
tests check they agree.
"""
from __future__ import annotations

import math

import torch

from mmtorchrl.physics.integrators import draw_noise, free_space_path, orientation_path, wrap_angle
from mmtorchrl.physics.maps import CONTACT, CUTOFF, ObstacleMap
from mmtorchrl.physics.motors import MotorParams

B_PP = 2.2974  # kT/a
KAPPA = 1.0 / 0.030  # 1/(30 nm) in units of a = 1 um
DRIFT_CAP = 0.25  # a per substep
CONTACT_TOL = 1e-3  # accepted positions keep >= CONTACT - CONTACT_TOL from every pixel centre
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


def _window(omap: ObstacleMap, xy: torch.Tensor):
    """5x5 pixel window around each point: occupancy (M, 25) and rel vectors motor - pixel."""
    offs = _offsets(xy.device)
    x = xy[:, 0]
    y = omap.wrap_y(xy[:, 1])
    ci = torch.floor(x + 0.5).long()
    cj = torch.floor(y + 0.5).long()
    pi = ci[:, None] + offs[:, 0]
    pj = cj[:, None] + offs[:, 1]
    Hp, Wp = omap.padded.shape
    occ = omap.padded[(pi + omap.pad).clamp(0, Hp - 1), (pj + omap.pad).clamp(0, Wp - 1)].bool()
    relx = x[:, None] - pi.to(xy.dtype)
    rely = y[:, None] - pj.to(xy.dtype)
    return occ, relx, rely


def obstacle_force(omap: ObstacleMap, xy: torch.Tensor) -> torch.Tensor:
    """Total Eq. 7 force (M, 2) in kT/a at positions xy (M, 2)."""
    occ, relx, rely = _window(omap, xy)
    fx, fy = obstacle_force_from_rel(relx, rely, occ)
    return torch.stack([fx, fy], -1)


def is_valid_position(omap: ObstacleMap, xy: torch.Tensor) -> torch.Tensor:
    """In the map, not in an obstacle pixel and >= 2a - tol from every pixel centre. (M,) bool."""
    occ, relx, rely = _window(omap, xy)
    d2 = relx * relx + rely * rely
    lim = (CONTACT - CONTACT_TOL) ** 2
    return omap.in_bounds(xy) & ~(occ & (d2 < lim)).any(-1)


def crossed_pixel_centre(omap: ObstacleMap, cand: torch.Tensor, start: torch.Tensor, window=None) -> torch.Tensor:
    """(M,) bool: the candidate overlaps (centre distance < 2a) an obstacle pixel whose centre it has
    passed, seen from the substep's start: (cand - pixel) . (start - pixel) < 0. Projecting such a
    candidate out of its pixels would push it out on the far side of the wall (tunnelling), so its
    translation is rejected. A motor sliding along a wall never meets this: its start and candidate
    lie on the same side of every pixel it touches. `window`: `_window(omap, cand)` if already made."""
    occ, relx, rely = _window(omap, cand) if window is None else window
    sx = relx + (start[:, 0] - cand[:, 0])[:, None]
    sy = rely + (start[:, 1] - cand[:, 1])[:, None]
    return (occ & (relx * relx + rely * rely < CONTACT * CONTACT) & (relx * sx + rely * sy < 0)).any(-1)


def _project_out(omap: ObstacleMap, xy: torch.Tensor, window=None) -> torch.Tensor:
    """`window`: `_window(omap, xy)` of the first iteration, if already made."""
    for i in range(_PROJECTION_ITERS):
        occ, relx, rely = window if i == 0 and window is not None else _window(omap, xy)
        d = torch.sqrt(relx * relx + rely * rely).clamp(min=1e-6)
        push = torch.where(occ & (d < CONTACT), (CONTACT - d) / d, torch.zeros_like(d))
        xy = xy + torch.stack([(push * relx).sum(-1), (push * rely).sum(-1)], -1)
    return xy


def obstacle_substeps_torch(pose, w, v, params: MotorParams, noise, omap: ObstacleMap):
    """Per-substep integration with Eq. 7 forces and hard-core contact (torch, any device)."""
    theta_start, theta_end = orientation_path(pose[:, 2], w, params, noise[..., 2])
    xy = pose[:, :2].clone()
    step = (v * params.dt)[:, None]
    prop = torch.stack([step * torch.cos(theta_start), step * torch.sin(theta_start)], -1)  # (M, S, 2)
    sig = params.sigma_r
    for k in range(params.n_substeps):
        drift = params.mobility * params.dt * obstacle_force(omap, xy)
        norm = drift.norm(dim=-1, keepdim=True)
        drift = drift * torch.clamp(DRIFT_CAP / norm.clamp(min=1e-12), max=1.0)
        cand = xy + drift + prop[:, k]
        if sig > 0:
            cand = cand + sig * noise[:, k, :2]
        window = _window(omap, cand)  # read by both: the crossing test and the first projection
        crossed = crossed_pixel_centre(omap, cand, xy, window)
        cand = _project_out(omap, cand, window)
        ok = is_valid_position(omap, cand) & ~crossed
        xy = torch.where(ok[:, None], cand, xy)
    return torch.cat([xy, wrap_angle(theta_end)[:, None]], -1)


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

    @numba.njit(cache=True, parallel=True)
    def _nb_channel_step(pose, prop, noise, sig_r, mob_dt, noff, ncnt, pad, clearance, res,
                         H, Wm, periodic, out):
        """Whole control step per motor. The clearance grid short-cuts are exact: beyond the
        cut-off the force is zero, and a candidate whose clearance bound is >= 2a is valid."""
        N = pose.shape[0]
        S = noise.shape[1]
        for m in numba.prange(N):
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
                if _nb_clearance(cx, cy, clearance, res, H, Wm, periodic) >= CONTACT:
                    x = cx
                    y = cy
                    continue
                crossed, _unused = _nb_window_push(cx, cy, noff, ncnt, pad, H, Wm, periodic, 3, x, y)
                if crossed > 0.5:  # past a pixel centre: the projection would push it out beyond the wall
                    continue
                for _ in range(_PROJECTION_ITERS):
                    px, py = _nb_window_push(cx, cy, noff, ncnt, pad, H, Wm, periodic, 1)
                    cx += px
                    cy += py
                ok, _unused = _nb_window_push(cx, cy, noff, ncnt, pad, H, Wm, periodic, 2)
                if ok > 0.5:
                    x = cx
                    y = cy
            out[m, 0] = x
            out[m, 1] = y

    @numba.njit(cache=True, parallel=True)
    def _nb_sensor_crop(pose, padded, pad, W, Wm, periodic, out):
        N = pose.shape[0]
        Hp, Wp = padded.shape
        c0 = (W - 1) / 2.0
        for m in numba.prange(N):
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


def channel_step_numba(pose, w, v, params: MotorParams, omap: ObstacleMap, noise):
    """CPU fast path of `channel_step`: orientations and propulsion vectorised in torch (they do
    not depend on position), positions in one compiled loop per motor."""
    theta_start, theta_end = orientation_path(pose[:, 2], w, params, noise[..., 2])
    step = (v * params.dt)[:, None]
    prop = torch.stack([step * torch.cos(theta_start), step * torch.sin(theta_start)], -1)
    xy = torch.empty(pose.shape[0], 2, dtype=pose.dtype)
    H, Wm = omap.grid.shape
    noff, ncnt = omap.neighbor_table()
    _nb_channel_step(
        pose.detach().contiguous().numpy(), prop.detach().numpy(), noise.detach().contiguous().numpy(),
        float(params.sigma_r), float(params.mobility * params.dt), noff, ncnt, int(omap.pad),
        omap.clearance.numpy(), int(omap.res), int(H), int(Wm), bool(omap.periodic), xy.numpy(),
    )
    return torch.cat([xy, wrap_angle(theta_end)[:, None]], -1)


def sensor_crop_numba(omap: ObstacleMap, pose: torch.Tensor, W: int) -> torch.Tensor:
    out = torch.empty(pose.shape[0], 1, W, W, dtype=torch.uint8)
    _nb_sensor_crop(pose.detach().contiguous().numpy(), omap.padded.numpy(), int(omap.pad), int(W),
                    int(omap.grid.shape[1]), bool(omap.periodic), out.numpy())
    return out


def use_numba(device, backend: str) -> bool:
    if backend == "numba" and not _HAVE_NUMBA:
        raise RuntimeError("backend='numba' requested but numba is not installed")
    return (backend == "numba" or backend == "auto") and _HAVE_NUMBA and torch.device(device).type == "cpu"


def channel_step(
    pose: torch.Tensor,
    w: torch.Tensor,
    v: torch.Tensor,
    params: MotorParams,
    omap: ObstacleMap,
    noise: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
    backend: str = "auto",
) -> torch.Tensor:
    """One control step in a map, pose (N, 3) -> (N, 3).

    torch backend: motors whose whole free-space path keeps more than the cut-off from every
    pixel take the vectorised free-space kernel (exact: the force is zero there), the others the
    per-substep loop. numba backend (CPU, 'auto'): one compiled loop per motor with the same
    arithmetic and the same exact short-cuts.
    """
    if noise is None:
        noise = draw_noise(pose.shape[0], params, generator=generator, device=pose.device, dtype=pose.dtype)
    if use_numba(pose.device, backend):
        return channel_step_numba(pose, w, v, params, omap, noise)
    xy_path, theta_end = free_space_path(pose, w, v, params, noise)
    far = (omap.clearance_at(xy_path) > CUTOFF).all(dim=1)
    out = torch.cat([xy_path[:, -1], wrap_angle(theta_end)[:, None]], -1)
    near = torch.nonzero(~far).squeeze(-1)
    if near.numel():
        out[near] = obstacle_substeps_torch(pose[near], w[near], v[near], params, noise[near], omap)
    return out
