"""Dynamic-programming controllers for free space: a near-optimal classical bar (`baseline:dp`).

In free space a control step does not depend on where the motor is, only on its action and the
noise, and the task only on the target in the motor frame (forward, left) and the time. So the
whole problem lives on a 2-D grid of motor-frame targets, and finite-horizon dynamic programming
on that grid gives a controller that is optimal up to the discretisation:

- actions: a grid of normalised actions per motor type (`action_grid`);
- transitions: one physics step (the env's own `free_space_step`) from pose (0, 0, 0) for every
  action and each of `samples` fixed noise draws (common random numbers: the same draws for every
  grid state and action, so comparing actions is not blurred by independent noise); the new
  motor-frame target of grid state s is R(-theta') (s - r'), read back by bilinear interpolation;
- objective, by task: timed_arrival: +1 for an arrival with T_c <= t <= T_c + window, -1 before
  T_c, 0 later (horizon T_c + window); navigation / localization: minimise the time to reach the
  arrival circle (each step costs t_c; a state off the grid or unarrived at the horizon costs
  `miss_cost`); objective "stay" (`--objective stay`, not the default for any task): minimise the
  summed distance to the target after each step over the horizon, the localization error sigma
  (Eq. 5) of a long run;
- policy: greedy on the interpolated Q of the current step. Beyond the grid or the horizon it
  falls back to the `steer` / `cone` baseline.

The model is exact except for (i) the grid (bilinear values between nodes), (ii) the finite noise
sample and (iii) the action grid; `predicted_value` reports what the table expects at a state, and
the evaluation compares it with what the controller then achieves in the env (fresh noise).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from mmtorchrl.config_rules import check_dataclass
from mmtorchrl.errors import ConfigError
from mmtorchrl.physics.integrators import free_space_step
from mmtorchrl.physics.motors import action_to_controls


@dataclass(frozen=True)
class DPSettings:
    """Defaults: timed arrival (Fig. 6 starts 28a from the target, so the grid spans +-30a). For the
    other tasks `DPSettings.navigation()` (+-14a at 0.25a: Fig. 3's target 10a ahead)."""

    half_width: float = 30.0  # grid of motor-frame targets [-h, h]^2, in a
    spacing: float = 0.4  # grid spacing, a
    samples: int = 48  # noise draws per (state, action), shared by all states and actions
    w_levels: int = 9  # w' in linspace(-1, 1, w_levels)
    v_levels: int = 5  # v' in linspace(0, 1, v_levels)
    horizon: float = 4.0  # navigation / localization: look-ahead in tau
    miss_cost: float = 2.0  # "arrive": tau charged when off the grid or not arrived (unused by timed / stay)
    seed: int = 0
    objective: str = "auto"  # auto: timed for timed_arrival, else arrive; "arrive"; "stay" (sigma)
    far: str = "steer"  # untimed: off the grid the steer / cone rule ("steer") or the transport DP's controller
                        # towards the target's direction ("transport", TransportDPPolicy)

    RULES = {"half_width": ">0", "spacing": ">0", "samples": "int>=1", "w_levels": "int>=2", "v_levels": "int>=2",
             "horizon": ">0", "miss_cost": ">=0", "seed": "int>=0", "objective": ("auto", "arrive", "stay"),
             "far": ("steer", "transport")}

    def __post_init__(self):
        check_dataclass(self, self.RULES, "dp")
        if self.spacing > self.half_width:
            raise ConfigError(f"dp.spacing: must be at most dp.half_width ({self.half_width}) for a grid of more "
                              f"than one node, got {self.spacing}")

    @classmethod
    def navigation(cls, **kw) -> "DPSettings":
        return cls(**{"half_width": 14.0, "spacing": 0.25, **kw})

    @classmethod
    def for_task(cls, task: str) -> "DPSettings":
        return cls() if task == "timed_arrival" else cls.navigation()

    @classmethod
    def stay(cls, params, **kw) -> "DPSettings":
        """Objective "stay" (sigma) with a grid scaled to the noise: l = sqrt(2 D_t t_c) is the
        diffusion per axis in one step; the grid spans +-max(6a, 12 l) with spacing max(0.125a, l / 4)
        (+-6a at 0.137a for lambda = 0.194; the same ~9k nodes at every lambda), 3 tau horizon."""
        ell = math.sqrt(2.0 * params.D_t * params.t_c) if params.translational_noise else 0.0
        return cls(**{"half_width": max(6.0, 12.0 * ell), "spacing": max(0.125, ell / 4.0), "horizon": 3.0,
                      "objective": "stay", **kw})

    @classmethod
    def resolve(cls, task: str, params, **given) -> "DPSettings":
        """The table for `task` with the `given` fields: objective "stay" starts from `stay(params)`,
        anything else from `for_task(task)`."""
        if given.get("objective") == "stay":
            return cls.stay(params, **given)
        return dataclasses.replace(cls.for_task(task), **given)


def one_step(params, motor: str, actions: torch.Tensor, samples: int, seed: int, dtype=torch.float32) -> torch.Tensor:
    """New pose (A, M, 3) after one env physics step from pose (0, 0, 0) for every action (A, dim)
    and each of M fixed noise draws (the same draws for every action)."""
    A = actions.shape[0]
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn(samples, params.n_substeps, 3, generator=g, dtype=dtype)
    a = actions.to(dtype)[:, None, :].expand(A, samples, -1).reshape(A * samples, -1)
    w, v = action_to_controls(motor, a, params.v_max, params.w_max)
    pose = free_space_step(torch.zeros(A * samples, 3, dtype=dtype), w, v, params, noise=noise.repeat(A, 1, 1))
    return pose.reshape(A, samples, 3)


def action_grid(motor: str, s: DPSettings) -> torch.Tensor:
    """(A, action_dim) normalised actions the DP chooses among."""
    w = torch.linspace(-1.0, 1.0, s.w_levels)
    v = torch.linspace(0.0, 1.0, s.v_levels)
    if motor == "rotor":
        return w[:, None]
    if motor == "translator":
        return v[:, None]
    return torch.cartesian_prod(w, v)


class GridValue:
    """Bilinear reads of per-node tables on the (G, G) grid of motor-frame targets."""

    def __init__(self, half_width: float, spacing: float):
        self.L, self.h = float(half_width), float(spacing)
        self.G = int(round(2 * self.L / self.h)) + 1
        g = torch.linspace(-self.L, self.L, self.G)
        f, l = torch.meshgrid(g, g, indexing="ij")
        self.nodes = torch.stack([f.reshape(-1), l.reshape(-1)], -1)  # (G*G, 2)

    def inside(self, p: torch.Tensor) -> torch.Tensor:
        return p.abs().amax(-1) <= self.L

    def corners(self, p: torch.Tensor):
        """Flat node indices (4, ...) and weights (4, ...) of points p (..., 2), clamped to the grid."""
        u = ((p + self.L) / self.h).clamp(0, self.G - 1.001)
        i0 = u.floor().long()
        fr = u - i0
        a, b = i0[..., 0], i0[..., 1]
        idx = torch.stack([a * self.G + b, (a + 1) * self.G + b, a * self.G + b + 1, (a + 1) * self.G + b + 1])
        fx, fy = fr[..., 0], fr[..., 1]
        wts = torch.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy])
        return idx, wts

    def read(self, table: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """table (G*G, ...) at points p (N, 2) -> (N, ...)."""
        idx, wts = self.corners(p)
        shape = (4, p.shape[0]) + (1,) * (table.dim() - 1)
        return (wts.reshape(shape) * table[idx]).sum(0)


class DPTable:
    """Q tables (T, G*G, A) of the finite-horizon problem for one motor and task."""

    def __init__(self, params, motor: str, task, settings: DPSettings = DPSettings(), progress: bool = False):
        self.s, self.motor, self.task, self.t_c = settings, motor, task, float(params.t_c)
        self.grid = GridValue(settings.half_width, settings.spacing)
        self.actions = action_grid(motor, settings)
        objective = settings.objective
        self.timed = self.is_timed(task, settings)
        self.stay = objective == "stay"
        if self.timed:
            self.T = int(round((task.T_c + 1.0) / self.t_c))
        else:
            self.T = int(round(settings.horizon / self.t_c))
        self.Q = self._solve(params, progress)

    @staticmethod
    def is_timed(task, settings: DPSettings) -> bool:
        """Whether the table for `task` and `settings` is the timed-arrival one (known before solving it)."""
        return task.name == "timed_arrival" and settings.objective == "auto"

    def _solve(self, params, progress: bool) -> torch.Tensor:
        from tqdm.auto import tqdm

        new = one_step(params, self.motor, self.actions, self.s.samples, self.s.seed)
        nodes = self.grid.nodes  # (ns, 2)
        d = nodes[:, None, None, :] - new[None, :, :, :2]  # (ns, A, M, 2) target - new position
        dist = d.norm(dim=-1)
        arrived = (dist < self.task.threshold) & (not self.stay)  # "stay": arriving does not end it
        c, s = torch.cos(new[..., 2]), torch.sin(new[..., 2])
        rel = torch.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)
        live = (~arrived & self.grid.inside(rel)).float()
        idx, wts = self.grid.corners(rel)
        wts = wts * live  # off the grid or arrived: no continuation value
        arrived = arrived.float()
        ns, A = nodes.shape[0], self.actions.shape[0]
        Q = torch.empty(self.T, ns, A)
        T_c = int(round(self.task.T_c / self.t_c))
        # value after the horizon: 0 (timed: no reward later; stay: nothing more counted), or the
        # miss cost of not having arrived
        V = torch.zeros(ns) if (self.timed or self.stay) else torch.full((ns,), -float(self.s.miss_cost))
        for t in tqdm(range(self.T - 1, -1, -1), desc=f"dp {self.motor}", disable=not progress, leave=False):
            cont = (wts * V[idx]).sum(0)  # (ns, A, M)
            if self.stay:
                # off the grid: charged as if at the grid's edge for the rest of the horizon
                q = -self.t_c * dist + cont + (1 - live) * (-self.t_c * (self.T - 1 - t) * self.grid.L)
            elif self.timed:
                tn = t + 1
                r = 1.0 if T_c <= tn <= self.T else (-1.0 if tn < T_c else 0.0)
                q = arrived * r + cont
            else:
                off = (1 - arrived) * (1 - live) * (-float(self.s.miss_cost))
                q = -self.t_c + cont + off
            Q[t] = q.mean(-1)
            V = Q[t].amax(-1)
        return Q

    def predicted_value(self, local: torch.Tensor, step: int = 0) -> torch.Tensor:
        """The table's optimal value at motor-frame targets local (N, 2) and control step `step`:
        the expected reward (timed: P(window) - P(early)), minus the expected time to arrive, or
        ("stay") minus the time integral of the distance over the horizon, in a tau."""
        return self.grid.read(self.Q[min(step, self.T - 1)], local).amax(-1)


class DPPolicy(torch.nn.Module):
    """policy(td) -> td with the DP's greedy action; `fallback` (a BaselinePolicy; with `settings.far =
    "transport"` the TransportDPPolicy instead) off the grid and, timed, past T_c + 1 tau. Untimed
    objectives act on the full-horizon table Q[0] at every step (receding horizon). The table lives
    on the CPU: on a CUDA env each call copies the motor-frame targets to the host and the actions
    back (a baseline, not a hot loop)."""

    def __init__(self, env, fallback, settings: DPSettings | None = None, progress: bool = False):
        super().__init__()
        if env.prepared_map is not None:
            raise ConfigError("baseline:dp needs world=free_space (its state is the motor-frame target only)")
        settings = settings or DPSettings.for_task(env.task.name)
        if settings.far == "transport" and DPTable.is_timed(env.task, settings):  # before the solve
            raise ConfigError("dp.far: 'transport' ignores the time, so it cannot finish a timed arrival; "
                              "allowed with task=timed_arrival: steer (or objective arrive / stay)")
        self.table = DPTable(env.params, env.motor, env.task, settings, progress)
        if settings.far == "transport":
            fallback = TransportDPPolicy(env, fallback.meta)
        self.fallback = fallback
        self.meta = dict(fallback.meta, baseline="dp")

    def forward(self, td):
        from mmtorchrl.controllers.steering import to_motor_frame

        pose = td.get("pose")
        local = to_motor_frame(pose, td.get("desired_goal"))
        self.fallback(td)
        fall = td.get("action")
        tab = self.table
        if tab.timed:
            k = torch.round(td.get("time").reshape(-1) / tab.t_c).long()
            use = tab.grid.inside(local) & (k < tab.T)
        else:
            k = torch.zeros(pose.shape[0], dtype=torch.long, device=pose.device)
            use = tab.grid.inside(local)
        k = k.clamp(0, tab.T - 1).cpu()
        idx, wts = tab.grid.corners(local.detach().cpu())
        q = (wts[..., None] * tab.Q[k[None, :], idx]).sum(0)  # (N, A) at each motor's own step
        best = q.argmax(-1)
        act = tab.actions[best].to(device=fall.device, dtype=fall.dtype)
        td.set("action", torch.where(use[:, None].to(fall.device), act, fall))
        return td


class TransportDP:
    """Transport towards a target far ahead (Fig. 4b: 1000a away), where the only state is the
    heading error phi in [-pi, pi): average-reward dynamic programming (relative value iteration)
    of the progress per control step along the target direction. Its gain / (v_max t_c) is the
    transport ceiling of the motor type (up to the grids), `action(phi)` its greedy controller."""

    def __init__(self, params, motor: str, settings: DPSettings = DPSettings(), phis: int = 360,
                 iters: int = 2000):
        self.motor, self.params = motor, params
        self.actions = action_grid(motor, settings)
        self.phi = torch.linspace(-math.pi, math.pi, phis + 1)[:-1]
        # one step from heading 0 per action and draw; from heading phi it is the same step rotated by phi.
        # Translational noise is left out: it adds exactly zero mean progress and does not touch the
        # heading, but a finite sample of it would bias the gain (0.52a per axis per step)
        quiet = dataclasses.replace(params, translational_noise=False)
        step = one_step(quiet, motor, self.actions, settings.samples, settings.seed, torch.float64)[None]
        ph = self.phi.to(torch.float64)[:, None, None]
        gain = torch.cos(ph) * step[..., 0] - torch.sin(ph) * step[..., 1]  # progress along +x (the target)
        u = (ph + step[..., 2] + math.pi) / (2 * math.pi) * phis  # next heading on the periodic grid
        i0 = u.floor().long() % phis
        fr = u - u.floor()
        # the draws as a transition matrix P (phis, A, phis): the mean over draws of the linear
        # interpolation weights, so a sweep is one product instead of a pass over every draw
        M = step.shape[-2]
        P = torch.zeros(phis, self.actions.shape[0], phis, dtype=torch.float64)
        P.scatter_add_(-1, i0, (1 - fr) / M).scatter_add_(-1, (i0 + 1) % phis, fr / M)
        gain = gain.mean(-1)  # (phis, A)
        h = torch.zeros(phis, dtype=torch.float64)
        for _ in range(iters):
            q = gain + P @ h  # (phis, A)
            hn = q.amax(-1)
            rho = hn[phis // 2]  # phi = 0 as the reference state
            hn = hn - rho
            done = torch.allclose(hn, h, atol=1e-10)
            h = hn
            if done:
                break
        self.q = q
        self.gain = float(rho)
        self.ceiling = self.gain / params.step_length

    def action(self, phi: torch.Tensor) -> torch.Tensor:
        """Greedy normalised action (N, action_dim) at heading errors phi (N,) (nearest grid point)."""
        n = self.phi.shape[0]
        i = torch.round((torch.remainder(phi + math.pi, 2 * math.pi)) / (2 * math.pi) * n).long() % n
        return self.actions[self.q[i.cpu()].argmax(-1)].to(phi.device)


# the transport table's grids (as `python -m mmtorchrl.cli.dp --task transport` solves it): 41 levels of w',
# 3 of v', 2048 noise draws
TRANSPORT_SETTINGS = DPSettings(w_levels=41, v_levels=3, samples=2048)


class TransportDPPolicy(torch.nn.Module):
    """policy(td) -> td with TransportDP's greedy action for the heading error towards the target,
    wherever it is: the transport-optimal controller for a target far away (`DPSettings.far =
    "transport"`: what `baseline:dp` does off its grid). Solved on the CPU when built (seconds; tens
    of seconds for full-control's 123 actions); on a CUDA env each call copies the heading errors to
    the host."""

    def __init__(self, env, meta: dict, settings: DPSettings = TRANSPORT_SETTINGS):
        super().__init__()
        self.dp = TransportDP(env.params, env.motor, settings)
        self.meta = dict(meta)

    def forward(self, td):
        from mmtorchrl.controllers.steering import to_motor_frame

        local = to_motor_frame(td.get("pose"), td.get("desired_goal"))
        phi = -torch.atan2(local[:, 1], local[:, 0])  # heading minus the direction to the target
        td.set("action", self.dp.action(phi).to(device=local.device, dtype=local.dtype))
        return td

