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
- timed (timed_arrival task): wait outside the arrival circle and go in at T_c. full_control and
  translator hold at d_hold until the last control step before T_c; a rotor, which cannot stop,
  loiters in a band around the target and heads in once its estimated travel time reaches T_c.

Baselines read the global pose and goal from the tensordict (and the planner the whole map):
they are classical controllers with full state, not observation-only agents.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch

from ..config_rules import check_dataclass, check_given
from ..physics.maps import CONTACT
from ..physics.motors import MOTOR_TYPES, ConfigError, shown

BASELINE_KINDS = ("auto", "steer", "cone", "planner", "timed", "dp")
TRANSLATOR_RULES = ("descent", "cone")
DESCENT_LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0)  # v' the descent rule tries


@dataclass(frozen=True)
class BaselineParams:
    """Tuned defaults (docs/EVALUATION.md, 'Baseline tuning')."""

    turn_gain: float = 1.0  # fraction of the heading error turned within one control step
    speed_exponent: float = 0.0  # full_control: v' <= cos(heading error)^k (0: full speed whenever it helps)
    cone: float = math.pi / 2  # translator: propel only when |heading error| < cone
    far_distance: float = 20.0  # translator: beyond this distance to go, any forward move helps
    aim_radius: float = 0.5  # translator, nearer: propel only if the heading passes this close ...
    aim_slope: float = 0.6  # ... plus this fraction of the distance to go
    lookahead: int = 5  # planner: waypoint this many pixels down the shortest path
    wall_penalty: float = 0.0  # planner: edge cost x (1 + p * max(0, 3.5 - clearance))
    d_hold: float = 3.5  # timed full_control / translator: wait at this distance from the target
    loiter_margin: float = 2.0  # timed rotor: keep >= 1 + R + margin from the target while waiting
    translator_rule: str = "descent"  # translator in a map: "descent" (below) or "cone" at the planner's waypoint
    pose_grid: float = 0.0  # > 0: the baseline reads its position rounded to this grid (1 = the sensor's pixel); 0: exact

    RULES = {"turn_gain": ">0", "speed_exponent": ">=0", "cone": "(0,pi]", "far_distance": ">=0", "aim_radius": ">=0",
             "aim_slope": ">=0", "lookahead": "int>=1", "wall_penalty": ">=0", "d_hold": ">=0", "loiter_margin": ">=0",
             "translator_rule": TRANSLATOR_RULES, "pose_grid": ">=0"}  # pose_grid 0: exact; else a spacing in a

    def __post_init__(self):
        check_dataclass(self, self.RULES, "baseline")


def heading_error(local: torch.Tensor) -> torch.Tensor:
    """Angle of a motor-frame vector (forward, left) from the heading, in (-pi, pi]."""
    return torch.atan2(local[..., 1], local[..., 0])


def to_motor_frame(pose: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
    """Global points xy (N, 2) in the motor frame (forward, left), not projected."""
    d = xy - pose[:, :2]
    c, s = torch.cos(pose[:, 2]), torch.sin(pose[:, 2])
    return torch.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], -1)


def ray_travel(local: torch.Tensor, d_stop) -> torch.Tensor:
    """Distance to travel along the heading to stop on the circle of radius d_stop around the
    target (or at the closest approach when the ray misses that circle); 0 if the target is behind."""
    fwd, lat = local[..., 0], local[..., 1]
    d_stop = torch.as_tensor(d_stop, dtype=local.dtype, device=local.device)
    inside = (d_stop * d_stop - lat * lat).clamp(min=0).sqrt()
    return (fwd - inside).clamp(min=0)


def steer_full_control(local, params: BaselineParams, turn: float, step: float, d_stop=0.0):
    """(w', v') turning towards the motor-frame target `local`; turn = w_max t_c, step = v_max t_c."""
    phi = heading_error(local)
    w = (params.turn_gain * phi / turn).clamp(-1, 1)
    cos = torch.cos(phi).clamp(min=0)
    v = torch.minimum(cos.pow(params.speed_exponent), ray_travel(local, d_stop) / step).clamp(0, 1)
    return torch.stack([w, v], -1)


def steer_rotor(local, params: BaselineParams, turn: float):
    """w' turning towards the motor-frame target `local`; turn = w_max t_c."""
    phi = heading_error(local)
    return (params.turn_gain * phi / turn).clamp(-1, 1)[:, None]


def cone_translator(local, params: BaselineParams, step: float, d_stop=0.0, to_go=None):
    """v' for a translator: far from the target (to_go > far_distance) propel whenever the target
    lies within the cone; nearer, only when the heading passes within aim_radius + aim_slope *
    to_go of it (a sloppy shot near the target costs a long wait for the next orientation)."""
    phi = heading_error(local)
    to_go = local.norm(dim=-1) if to_go is None else to_go
    accurate = local[..., 1].abs() < params.aim_radius + params.aim_slope * to_go
    go = (phi.abs() < params.cone) & ((to_go > params.far_distance) | accurate)
    v = torch.where(go, ray_travel(local, d_stop) / step, torch.zeros_like(phi)).clamp(0, 1)
    return v[:, None]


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
        out = dict(D=D.reshape(-1), ahead=ahead, pts=pts.reshape(-1, 2), H=H, L=L, y_lo=y_lo,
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
            ci = torch.floor(p[:, 0] + 0.5).long()
            cj = torch.floor(p[:, 1] + 0.5).long() - f["y_lo"]
            best_score = torch.full((sel.numel(),), float("inf"), device=xy.device)
            best_idx = torch.zeros(sel.numel(), dtype=torch.long, device=xy.device)
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    i = (ci + di).clamp(0, f["H"] - 1)
                    j = (cj + dj).clamp(0, f["L"] - 1)
                    idx = i * f["L"] + j
                    score = f["D"][idx] + (f["pts"][idx] - p).norm(dim=-1)
                    better = score < best_score
                    best_score = torch.where(better, score, best_score)
                    best_idx = torch.where(better, idx, best_idx)
            wp = f["pts"][f["ahead"][best_idx]]
            near = ~torch.isfinite(best_score) | (f["D"][best_idx] <= self.params.lookahead + 1.0)
            out[sel] = torch.where(near[:, None], goal[sel], wp)
            to_go[sel] = torch.where(torch.isfinite(best_score), best_score, (goal[sel] - p).norm(dim=-1))
        return out, to_go


class BaselinePolicy(torch.nn.Module):
    """policy(td) -> td with td["action"] for one motor type, bound to one env (its map, task,
    motor parameters and device). Vectorised over the batch: no per-motor Python loop."""

    def __init__(self, env, kind: str = "auto", params: BaselineParams | None = None):
        super().__init__()
        if kind not in BASELINE_KINDS:
            raise ConfigError(f"baseline kind: unknown {shown(kind)}; allowed: {', '.join(BASELINE_KINDS)}")
        if kind == "dp":
            raise ConfigError("baseline kind 'dp' is built by make_baseline(env, 'dp') (mmtorchrl.eval.dp)")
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
        rule = {"full_control": "steer", "rotor": "steer", "translator": "descent" if self.descent else "cone"}[self.motor]
        name = ("planner+" if self.planner else "") + rule + ("+timed" if self.timed else "")
        self.meta = dict(env.meta, kind="baseline", baseline=name, motor=self.motor, R=self.R)

    def forward(self, td):
        pose, goal = td.get("pose"), td.get("desired_goal")
        if self.params.pose_grid > 0:  # only the position it reads: the motor moves from its exact pose
            g = float(self.params.pose_grid)
            pose = torch.cat([torch.round(pose[:, :2] / g) * g, pose[:, 2:]], dim=-1)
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
        from .dp_channel import channel_outcomes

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


def parse_baseline(spec: str):
    """'baseline[:kind][@motor[_R<r>]]' -> (kind, motor or None, R or None)."""
    if not isinstance(spec, str) or not spec.startswith("baseline"):
        raise ConfigError(f"policy: {shown(spec)} is not a baseline name (baseline[:kind][@motor[_R<r>]])")
    rest = spec[len("baseline"):]
    motor = R = None
    if "@" in rest:
        rest, m = rest.split("@", 1)
        if "_R" in m and m.rsplit("_R", 1)[1].replace(".", "", 1).isdigit():
            m, r = m.rsplit("_R", 1)
            R = float(r)
        motor = m
        if motor not in MOTOR_TYPES:
            raise ConfigError(f"policy {shown(spec)}: unknown motor {shown(motor)}; allowed: {', '.join(MOTOR_TYPES)}")
    kind = rest[1:] if rest.startswith(":") else ("auto" if rest == "" else None)
    if kind not in BASELINE_KINDS:
        raise ConfigError(f"policy {shown(spec)}: unknown baseline kind; write baseline[:kind][@motor[_R<r>]] "
                          f"with kind in {', '.join(BASELINE_KINDS)}")
    return kind, motor, R


def make_baseline(env, kind: str = "auto", dp_settings=None, **params):
    """Baseline bound to `env`; params override BaselineParams fields. kind "dp": the dynamic-
    programming controller of `mmtorchrl.eval.dp` (free space), with the steer/cone rule as fallback;
    in the square or cross channel the transport DP of `mmtorchrl.eval.dp_channel` for targets far
    ahead along +y, with the planner for the others (ChannelHybridPolicy)."""
    check_given(BaselineParams, params, "baseline")
    if kind == "dp" and env.prepared_map is not None:
        from .dp_channel import ChannelDPSettings, ChannelHybridPolicy

        if dp_settings is not None and not isinstance(dp_settings, ChannelDPSettings):
            raise ConfigError("dp: settings of the free-space DP (evaluate's `dp` node) do not apply in a "
                              "channel; the channel DP runs with ChannelDPSettings' defaults")
        planner = BaselinePolicy(env, "planner", replace(BaselineParams(), **params))
        return ChannelHybridPolicy(env, planner, dp_settings)
    if kind == "dp":
        from .dp import DPPolicy

        fallback = BaselinePolicy(env, "steer", replace(BaselineParams(), **params))
        return DPPolicy(env, fallback, dp_settings)
    return BaselinePolicy(env, kind, replace(BaselineParams(), **params))
