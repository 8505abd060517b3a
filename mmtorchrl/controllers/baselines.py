"""Classical baseline controllers, called exactly like a loaded policy: `policy(td) -> td` writes
td["action"] (N, action_dim) from a MotorEnv tensordict, and `policy.meta` describes it.

They are the bar the learned policies must clear, so each is tuned (docs/EVALUATION.md gives the
measured figures and the sweeps behind every default below):

- steer (full_control, rotor): turn towards the target, as fast as needed to face it by the end
  of the control step; full_control propels only as far as brings it closest to the target
  along its heading (no overshoot), weighted by cos(heading error)^k.
- cone (translator): propel only when the target lies within +-cone of the heading, and then
  only the distance that brings the motor closest to it. cone = pi/2 ("propel whenever it helps")
  gives transport v_max E[max(cos theta, 0)] = v_max / pi, the physical limit.
- planner (maps): a geodesic distance field over the 8-connected pixel grid where a motor fits
  (>= 2a from every obstacle pixel centre), edges near walls made dearer; the motor steers with
  the rules above at a waypoint a few pixels down the field's shortest path. A translator, which
  cannot steer, uses "descent" instead (`translator_rule`): it tries v' in {0, 1/4, ..., 1} through
  one noise-free env physics step (walls included) and takes the one that lowers the field's
  distance to go the most, or stays put when none lowers it.
- explorer (maps; `mmtorchrl.controllers.explorer`): the planner on the obstacles the motor's own
  sensor crops have shown it since its episode began, every unseen pixel counted free, replanned
  when a crop shows a new obstacle near its path: a local sensor with perfect memory.
- timed (timed_arrival task): wait outside the arrival circle and go in at T_c. full_control and
  translator hold at d_hold until the last control step before T_c; a rotor, which cannot stop,
  loiters in a band around the target and heads in once its estimated travel time reaches T_c.

Baselines read the global pose and goal from the tensordict (and the planner the whole map, the
explorer what its crops sampled of it): classical controllers with full state, not observation-only
agents.
"""
from __future__ import annotations

from dataclasses import replace

import torch

from mmtorchrl.config_rules import check_given
from mmtorchrl.controllers.explorer import ExplorerBaseline
from mmtorchrl.controllers.params import BaselineParams
from mmtorchrl.controllers.planner import GeodesicPlanner
from mmtorchrl.controllers.steering import (
    cone_translator,
    heading_error,
    steer_full_control,
    steer_rotor,
    to_motor_frame,
)
from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.names import BASELINE_KINDS
from mmtorchrl.physics.motors import ACTION_DIMS

DESCENT_LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0)  # v' the descent rule tries


class BaselinePolicy(torch.nn.Module):
    """policy(td) -> td with td["action"] for one motor type, bound to one env (its map, task,
    motor parameters and device). Vectorised over the batch: no per-motor Python loop."""

    def __init__(self, env, kind: str = "auto", params: BaselineParams | None = None):
        super().__init__()
        if kind not in BASELINE_KINDS:
            raise ConfigError(f"baseline kind: unknown {shown(kind)}; allowed: {', '.join(BASELINE_KINDS)}")
        if kind in ("dp", "explorer"):
            raise ConfigError(f"baseline kind {kind!r} is built by make_baseline(env, {kind!r})")
        self.motor = env.motor
        self.params = params or BaselineParams()
        self.v_max = env.params.v_max
        self.w_max = env.params.w_max
        self.t_c = env.params.t_c
        self.step_length = env.params.step_length
        self.R = env.params.R
        self.task = env.task
        use_map = env.prepared_map is not None and kind in ("auto", "planner")
        if kind == "planner" and env.prepared_map is None:
            raise ConfigError("baseline:planner needs a map world (square_channel, cross_channel or a map file)")
        self.planner = GeodesicPlanner(env.prepared_map, self.params) if use_map else None
        self.descent = (self.planner is not None and self.motor == "translator"
                        and self.params.translator_rule == "descent")
        self.physics = (env.params, env.prepared_map, env.backend)
        self.timed = kind == "timed" or (kind == "auto" and env.task.name == "timed_arrival")
        self.kind = kind
        rules = {"full_control": "steer", "rotor": "steer", "translator": "descent" if self.descent else "cone"}
        rule = rules[self.motor]
        name = ("planner+" if self.planner else "") + rule + ("+timed" if self.timed else "")
        self.meta = dict(env.meta, kind="baseline", baseline=name, motor=self.motor, R=self.R)

    def read_xy(self, xy: torch.Tensor) -> torch.Tensor:
        """The position (..., 2) the controller reads at xy: rounded to params.pose_grid where it is > 0."""
        if self.params.pose_grid > 0:
            g = float(self.params.pose_grid)
            return torch.round(xy / g) * g
        return xy

    def forward(self, td):
        pose, goal = td.get("pose"), td.get("desired_goal")
        if self.params.pose_grid > 0:  # only the position it reads: the motor moves from its exact pose
            pose = torch.cat([self.read_xy(pose[:, :2]), pose[:, 2:]], dim=-1)
        if self.planner is not None:
            aim, to_go = self.planner.waypoints(pose[:, :2], goal)
        else:
            aim, to_go = goal, None
        local = to_motor_frame(pose, aim)
        step = self.step_length
        p = self.params
        if self.timed and self.motor != "rotor":
            # wait at the hold point: d_hold from the target, on the motor's side of it (so a
            # motor pushed inside by noise backs out); go in when arrival can no longer be early
            t = td.get("time").reshape(-1)
            waiting = t < self.task.T_c - self.t_c - 1e-6
            d = local.norm(dim=-1, keepdim=True)
            hold = local - local / d.clamp(min=1e-6) * p.d_hold
            local = torch.where(waiting[:, None], hold, local)
        if self.motor == "full_control":
            action = steer_full_control(local, p, self.w_max * self.t_c, step)
        elif self.descent and not self.timed:
            action = self._descend(pose, goal, to_go)
        elif self.motor == "translator":
            action = cone_translator(local, p, step, 0.0, to_go)
        else:
            if self.timed:
                local = self._rotor_loiter(local, td.get("time").reshape(-1))
            action = steer_rotor(local, p, self.w_max * self.t_c)
        td.set("action", action.to(pose.dtype))
        return td

    def _descend(self, pose, goal, to_go):
        """Translator v' (N, 1): of DESCENT_LEVELS, the one whose noise-free step lands where the
        planner's distance to go is smallest, if that is below the distance to go now; else 0."""
        from mmtorchrl.controllers.dp_channel import channel_outcomes

        params, omap, backend = self.physics
        levels = torch.tensor(DESCENT_LEVELS, dtype=pose.dtype, device=pose.device)
        quiet = torch.zeros(1, params.n_substeps, 3, dtype=pose.dtype, device=pose.device)
        new = channel_outcomes(pose, levels[:, None], quiet, self.motor, params, omap, backend)[:, :, 0]  # (N, k, 3)
        k = levels.shape[0]
        _, after = self.planner.waypoints(new[..., :2].reshape(-1, 2), goal.repeat_interleave(k, 0))
        best_to_go, best = after.reshape(-1, k).min(1)
        return torch.where(best_to_go < to_go, levels[best], torch.zeros_like(to_go))[:, None]

    def _rotor_loiter(self, local, t):
        """Aim point for a timed rotor: towards the target once the estimated travel time
        (straight run plus the turn to face it) would land at or after T_c; before that, away
        from the target when inside the band's inner edge, else around it (target at 90 deg)."""
        d = local.norm(dim=-1)
        phi = heading_error(local)
        t_est = (d - self.task.threshold).clamp(min=0) / self.v_max + phi.abs() / self.w_max
        go = t + t_est >= self.task.T_c - 1e-6
        r_in = self.task.threshold + self.R + self.params.loiter_margin
        away = -local
        # tangent direction (target on the left) with a radial correction towards the band
        rad = local / d.clamp(min=1e-6)[:, None]
        tang = torch.stack([rad[:, 1], -rad[:, 0]], -1)
        k = ((d - (r_in + self.R)) / self.R).clamp(-1, 1)
        around = tang + k[:, None] * rad
        aim = torch.where((d < r_in)[:, None], away, around)
        return torch.where(go[:, None], local, aim)


def make_baseline(env, kind: str = "auto", dp_settings=None, **params):
    """Baseline bound to `env`; params override BaselineParams fields. kind "dp": the dynamic-
    programming controller of `mmtorchrl.controllers.dp` (free space), with the steer/cone rule as fallback;
    in the square or cross channel the transport DP of `mmtorchrl.controllers.dp_channel` for targets far
    ahead along +y, with the planner for the others (ChannelHybridPolicy). kind "explorer": an
    ExplorerBaseline (`mmtorchrl.controllers.explorer`), one per map of a MapStack."""
    check_given(BaselineParams, params, "baseline")
    if kind == "explorer" and env.prepared_map is None:
        raise ConfigError("baseline:explorer needs a map world (square_channel, cross_channel, world=random or a "
                          "map file); in free space it is baseline:steer")
    maps = getattr(env.prepared_map, "maps", None)  # a MapStack: one generated map per motor
    if maps is not None and len(maps) > 1:
        if kind == "dp":
            raise ConfigError(f"world.maps: the channel DP solves one channel, the env has {len(maps)} maps; allowed "
                              f"there: the other baseline kinds ({', '.join(k for k in BASELINE_KINDS if k != 'dp')})")
        return PerMapBaseline(env, kind, replace(BaselineParams(), **params))
    if kind == "dp" and env.prepared_map is not None:
        from mmtorchrl.controllers.dp_channel import ChannelDPSettings, ChannelHybridPolicy

        if dp_settings is not None and not isinstance(dp_settings, ChannelDPSettings):
            raise ConfigError("dp: settings of the free-space DP (evaluate's `dp` node) do not apply in a "
                              "channel; the channel DP runs with ChannelDPSettings' defaults")
        planner = BaselinePolicy(env, "planner", replace(BaselineParams(), **params))
        return ChannelHybridPolicy(env, planner, dp_settings)
    if kind == "explorer":
        p = replace(BaselineParams(), **params)
        return ExplorerBaseline(env, lambda omap: BaselinePolicy(_OneMapView(env, omap), "planner", p))
    if kind == "dp":
        from mmtorchrl.controllers.dp import DPPolicy

        fallback = BaselinePolicy(env, "steer", replace(BaselineParams(), **params))
        return DPPolicy(env, fallback, dp_settings)
    return BaselinePolicy(env, kind, replace(BaselineParams(), **params))


class _OneMapView:
    """What a BaselinePolicy reads of an env, with another map as the world: one of its MapStack, or
    what an explorer's motor has seen of it."""

    def __init__(self, env, omap):
        self.motor, self.params, self.task, self.backend = env.motor, env.params, env.task, env.backend
        self.meta, self.prepared_map, self.sensor_size = env.meta, omap, env.sensor_size


class PerMapBaseline(torch.nn.Module):
    """A baseline in an env whose motors each live in their own map (world.maps > 1): one
    BaselinePolicy per map of the MapStack (the planner reads that map only), each acting on the
    motors of its map. Called with the env's whole batch, rows in motor order."""

    def __init__(self, env, kind: str, params: BaselineParams):
        super().__init__()
        self.index = env.map_index
        def make(view):
            if kind != "explorer":
                return BaselinePolicy(view, kind, params)
            return ExplorerBaseline(view, lambda omap: BaselinePolicy(_OneMapView(view, omap), "planner", params))

        self.policies = torch.nn.ModuleList(make(_OneMapView(env, m)) for m in env.prepared_map.maps)
        self.rows = [torch.nonzero(self.index == k).squeeze(-1) for k in range(len(self.policies))]
        self.motor = env.motor
        self.meta = dict(self.policies[0].meta, maps=len(self.policies))

    def forward(self, td):
        n = td.batch_size[0] if td.batch_dims else 0
        if td.batch_dims != 1 or n != self.index.numel():
            raise ConfigError(f"baseline: with world.maps > 1 it acts on the env's whole batch of {self.index.numel()} "
                              f"motors (each in its own map); got a batch of {tuple(td.batch_size)}")
        state = td.select(*(k for k in ("pose", "desired_goal", "time", "step_count")
                            if k in td.keys()))  # what baselines read
        pose = state.get("pose")
        action = torch.empty(n, ACTION_DIMS[self.motor], dtype=pose.dtype, device=pose.device)
        for rows, policy in zip(self.rows, self.policies):
            if rows.numel():
                action[rows] = policy(state[rows]).get("action")
        td.set("action", action)
        return td
