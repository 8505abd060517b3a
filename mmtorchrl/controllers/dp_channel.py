"""Transport ceiling in an unbounded (periodic) channel: average-reward dynamic programming over
the motor's pose in one period of the channel (`python -m mmtorchrl.cli.dp --task channel_transport`).

Fig. 5e measures how far a motor gets along the channel axis +y in 50 tau. In the periodic channel
the problem is the same in every period, so its state is the pose (x, y mod P, theta) in one period
P of the map, and the best long-run speed along +y is the gain of an average-reward Markov decision
process on a grid over that box:

- nodes: x over the channel's width and y over one period at `spacing`, `headings` headings; a node
  where a motor does not fit (closer than 2a to an obstacle pixel) stands for the nearest point where
  it does;
- transitions: one env physics step (`channel_step`, obstacle repulsion and hard walls included)
  from every node for every action and each of `samples` fixed noise draws, taken in antithetic
  pairs (xi, -xi: the draws' translational noise sums to exactly zero, so a small sample does not
  bias the progress); the next pose is read back by trilinear interpolation (x clamped to the
  map, y and theta periodic);
- reward: the progress along +y of the step, in units of v_max t_c;
- relative value iteration gives the gain (the ceiling, in v_max, up to the grids and the noise
  sample) and a bias table h; the controller (`ChannelDPPolicy`) is greedy on one step of the real
  physics from the motor's actual pose: for each action it simulates the same draws and picks the
  largest mean progress + h(next pose).

It is a classical controller with full state (the pose), not an observation-only agent, and it
only knows "go along +y": it is the bar for Fig. 5e's transport, not for reaching a target.
`ChannelHybridPolicy` (`baseline:dp` in a channel world, also a training demonstrator:
`imitation.demonstrator=dp`) reaches targets with it: the DP's action while the target lies more
than `handover` a ahead along +y, the geodesic planner's otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from mmtorchrl.config_rules import check_dataclass
from mmtorchrl.controllers.dp import action_grid
from mmtorchrl.errors import ConfigError
from mmtorchrl.physics.integrators import standard_normal
from mmtorchrl.physics.maps import CONTACT
from mmtorchrl.physics.motors import action_to_controls
from mmtorchrl.physics.obstacles import channel_step


def channel_outcomes(pose, actions, noise, motor: str, params, omap, backend: str = "auto") -> torch.Tensor:
    """One `channel_step` from each pose (N, 3) for each normalised action (A, dim) and each noise
    draw (M, substeps, 3), the same draws for every pose and action: next poses (N, A, M, 3)."""
    n, A, M = pose.shape[0], actions.shape[0], noise.shape[0]
    out = []
    chunk = max(1, 65536 // (A * M))
    for s in range(0, n, chunk):
        p = pose[s:s + chunk]
        k = p.shape[0]
        a = actions[None, :, None, :].expand(k, A, M, -1).reshape(k * A * M, -1)
        w, v = action_to_controls(motor, a, params.v_max, params.w_max)
        xi = noise[None, None].expand(k, A, M, -1, -1).reshape(k * A * M, *noise.shape[1:])
        start = p[:, None, None, :].expand(k, A, M, 3).reshape(-1, 3)
        out.append(channel_step(start.contiguous(), w, v, params, omap, noise=xi.contiguous(),
                                backend=backend).reshape(k, A, M, 3))
    return torch.cat(out)


CHANNEL_DP_WORLDS = ("square_channel", "cross_channel")  # the channels with a periodic version


@dataclass(frozen=True)
class ChannelDPSettings:
    spacing: float = 0.5  # a, grid spacing in x and y
    headings: int = 24  # theta nodes over [-pi, pi)
    samples: int = 8  # noise draws per (node, action), in antithetic pairs
    w_levels: int = 5  # w' in linspace(-1, 1, w_levels) (full_control, rotor)
    v_levels: int = 5  # v' in linspace(0, 1, v_levels) (full_control, translator)
    iters: int = 3000  # relative value iteration: at most this many sweeps
    tol: float = 1e-6  # stop when the bias table changes by less than this (in v_max t_c)
    seed: int = 0
    handover: float = 10.0  # a: ChannelHybridPolicy hands over to the planner nearer than this along +y

    RULES = {"spacing": ">0", "headings": "int>=4", "samples": "int>=2", "w_levels": "int>=2", "v_levels": "int>=2",
             "iters": "int>=1", "tol": ">0", "seed": "int>=0", "handover": ">=0"}

    def __post_init__(self):
        check_dataclass(self, self.RULES, "channel dp")
        if self.samples % 2:
            raise ConfigError(f"channel dp.samples: must be even (antithetic pairs), got {self.samples}")


class ChannelTransportDP:
    """Gain (`ceiling`, v_max) and bias table of the transport problem in `env`'s periodic map."""

    def __init__(self, env, settings: ChannelDPSettings = ChannelDPSettings(), progress: bool = False):
        omap = env.prepared_map
        if omap is None or not omap.periodic:
            raise ConfigError("channel dp: needs a periodic map world (square_channel or cross_channel "
                              "with periodic=True)")
        self.env, self.s, self.omap = env, settings, omap
        self.params, self.motor = env.params, env.motor
        self.actions = action_grid(env.motor, settings)
        H, P = omap.shape
        self.P = float(P)
        self.nx = int(round((H - 1) / settings.spacing)) + 1
        self.ny = int(round(P / settings.spacing))
        self.hx, self.hy = (H - 1) / (self.nx - 1), P / self.ny
        self.K = int(settings.headings)
        g = torch.Generator().manual_seed(settings.seed)
        half = standard_normal(settings.samples // 2, self.params.n_substeps, 3, generator=g)
        self.noise = torch.cat([half, -half])  # antithetic pairs
        self.nodes = self._node_poses()
        self.ceiling, self.h, self.iterations = self._solve(progress)

    # ---- grid ---------------------------------------------------------------------------------
    def _node_poses(self) -> torch.Tensor:
        """(nx * ny * K, 3) poses of the nodes, x-major; positions where a motor does not fit moved
        to the nearest point where it does (periodic in y)."""
        xs = torch.arange(self.nx) * self.hx
        ys = torch.arange(self.ny) * self.hy
        xy = torch.stack(torch.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
        bad = self.omap.clearance_at(xy) < CONTACT
        free = self.omap.free_points(CONTACT)
        free = torch.cat([free + torch.tensor([0.0, dy]) for dy in (-self.P, 0.0, self.P)])
        near = torch.cdist(xy[bad], free).argmin(-1)
        xy[bad] = free[near]
        th = torch.arange(self.K) * (2 * math.pi / self.K) - math.pi
        xy = xy[:, None, :].expand(-1, self.K, 2)
        return torch.cat([xy, th[None, :, None].expand(xy.shape[0], -1, 1)], -1).reshape(-1, 3)

    def _corners(self, pose: torch.Tensor):
        """Flat node indices (8, ...) and trilinear weights (8, ...) of poses (..., 3)."""
        u = (pose[..., 0] / self.hx).clamp(0, self.nx - 1.001)
        v = torch.remainder(pose[..., 1], self.P) / self.hy
        w = torch.remainder(pose[..., 2] + math.pi, 2 * math.pi) / (2 * math.pi / self.K)
        i0, j0, k0 = u.floor().long(), v.floor().long(), w.floor().long()
        fu, fv, fw = u - i0, v - j0, w - k0
        idx, wts = [], []
        for di, a in ((0, 1 - fu), (1, fu)):
            for dj, b in ((0, 1 - fv), (1, fv)):
                for dk, c in ((0, 1 - fw), (1, fw)):
                    i, j, k = i0 + di, (j0 + dj) % self.ny, (k0 + dk) % self.K
                    idx.append((i * self.ny + j) * self.K + k)
                    wts.append(a * b * c)
        return torch.stack(idx), torch.stack(wts)

    def step(self, pose: torch.Tensor) -> torch.Tensor:
        """Next poses (N, A, M, 3) from poses (N, 3) for every action and draw (the env's physics)."""
        return channel_outcomes(pose, self.actions, self.noise, self.motor, self.params, self.omap, self.env.backend)

    def _solve(self, progress: bool):
        from tqdm.auto import tqdm

        new = self.step(self.nodes)  # (S, A, M, 3)
        reward = (new[..., 1] - self.nodes[:, None, None, 1]) / self.params.step_length
        idx, wts = self._corners(new)
        S = self.nodes.shape[0]
        h = torch.zeros(S, dtype=torch.float64)
        r = reward.double().mean(-1)
        wts = wts.double() / self.noise.shape[0]
        ref = S // 2
        rho = 0.0
        bar = tqdm(range(self.s.iters), desc=f"channel dp {self.motor}", disable=not progress, leave=False)
        for it in bar:
            q = r + (wts * h[idx]).sum(0).sum(-1)  # (S, A)
            hn = q.amax(-1)
            rho = float(hn[ref])
            hn = hn - rho
            delta = float((hn - h).abs().max())
            h = hn
            if delta < self.s.tol:
                break
        return rho, h.float(), it + 1  # sweeps: < settings.iters when converged to tol

    # ---- controller ---------------------------------------------------------------------------
    def q_values(self, pose: torch.Tensor) -> torch.Tensor:
        """Mean progress + bias of one real physics step, (N, A), from poses (N, 3)."""
        new = self.step(pose)
        reward = (new[..., 1] - pose[:, None, None, 1]) / self.params.step_length
        idx, wts = self._corners(new)
        return (reward + (wts * self.h[idx]).sum(0)).mean(-1)


class ChannelDPPolicy(torch.nn.Module):
    """policy(td) -> td: the greedy action of a ChannelTransportDP (transport along +y)."""

    def __init__(self, dp: ChannelTransportDP):
        super().__init__()
        self.dp = dp
        self.meta = dict(dp.env.meta, kind="baseline", baseline="channel_dp")

    def forward(self, td):
        pose = td.get("pose")
        q = self.dp.q_values(pose.detach().cpu().float())
        td.set("action", self.dp.actions[q.argmax(-1)].to(device=pose.device, dtype=pose.dtype))
        return td


_SOLVED: dict = {}  # solved tables by (motor, params, world, settings, backend): one solve per process


def solved_channel_dp(env, settings: ChannelDPSettings = ChannelDPSettings(), progress: bool = False):
    """ChannelTransportDP of `env`'s motor and noise in the periodic version of its channel (solved
    once per process for each motor, noise, world and settings)."""
    from mmtorchrl.envs import MotorEnv

    if env.world not in CHANNEL_DP_WORLDS:
        raise ConfigError(f"baseline:dp in a map: world {env.world!r} has no periodic version; allowed: "
                          f"free_space (the free-space DP), {', '.join(CHANNEL_DP_WORLDS)}")
    p = env.params
    key = (env.motor, p, env.world, settings, env.backend)
    if key not in _SOLVED:
        periodic = MotorEnv(motor=env.motor, R=p.R, world=env.world, periodic=True, num_envs=1, max_steps=None,
                            D_t=p.D_t, translational_noise=p.translational_noise,
                            rotational_noise=p.rotational_noise, sensor_size=env.sensor_size, backend=env.backend)
        _SOLVED[key] = ChannelTransportDP(periodic, settings, progress)
    return _SOLVED[key]


class ChannelHybridPolicy(torch.nn.Module):
    """policy(td) -> td in a square or cross channel (finite or periodic): the transport DP's greedy
    action for motors whose target lies more than `settings.handover` a ahead along +y, the
    planner's action (`planner`, a BaselinePolicy) for the others. The DP knows one direction only, so
    targets behind the motor or close to it are the planner's. Tables on the CPU (a baseline)."""

    default_settings = ChannelDPSettings()  # the grid when none is given (e.g. as a training demonstrator)

    def __init__(self, env, planner, settings: ChannelDPSettings | None = None, progress: bool = False):
        super().__init__()
        self.s = settings or self.default_settings
        self.dp = solved_channel_dp(env, self.s, progress)
        self.planner = planner
        self.meta = dict(planner.meta, baseline="channel_dp+" + planner.meta["baseline"])

    def forward(self, td):
        self.planner(td)
        action = td.get("action")
        pose = td.get("pose")
        far = (td.get("desired_goal")[:, 1] - pose[:, 1]) > self.s.handover
        if bool(far.any()):
            q = self.dp.q_values(pose[far].detach().cpu().float())
            action = action.clone()
            action[far] = self.dp.actions[q.argmax(-1)].to(device=action.device, dtype=action.dtype)
            td.set("action", action)
        return td
