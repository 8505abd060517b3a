"""Evaluation protocols of the paper's figures (its Methods 5.2; docs/EVALUATION.md), for any policy.

A policy is anything with `policy(td) -> td` writing td["action"] and a `.meta` dict: a trained
checkpoint or shipped name (`mmtorchrl.load_policy`) or a classical baseline
(`baseline[:kind][@motor[_R<r>]]`, see `mmtorchrl.controllers.baselines`). Each protocol runs all of its
runs as one MotorEnv batch, returns a results dict of figures, each {label: summary(n, mean,
std, ci95)}, and writes raw series as CSV and the paper-style figures as PNG (and to TensorBoard)
through `mmtorchrl.eval.figures`.
"""
from __future__ import annotations

import csv
import os
import sys
from dataclasses import dataclass, field
from typing import Callable

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from mmtorchrl.config_rules import check_given
from mmtorchrl.controllers.baselines import make_baseline
from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.rollout import rollout, start_state, steps_for
from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.eval import figures
from mmtorchrl.eval.stats import arrival_summary, lower_median, proportion, summary
from mmtorchrl.names import EXPERIMENTS, experiment_names, parse_baseline
from mmtorchrl.physics.motors import ACTION_NAMES, DEFAULT_R, mirror_action

CHANNEL_GOALS = {"square_channel": (14.0, 105.0), "cross_channel": (14.0, 115.0)}  # Fig. 5a-d trajectories
FIRST_PASSAGE_GOAL = (14.0, 105.0)  # Fig. 5f, both channels: square vs cross over the same 100a
# Seed offsets of the channel runs, by world name (not by position in evaluate.channels.worlds, so
# worlds=[cross_channel] alone draws the same noise as the default list): first passage 20 + k,
# transport 30 + k, the cross channel's own trajectory runs 50 + k. mmtorchrl.controllers.dp_channel's
# transport check uses the same.
CHANNEL_SEED_INDEX = {"square_channel": 0, "cross_channel": 1}
# Seed offsets of the Fig. 4c runs, by the value of lambda (not its position in
# evaluate.localization.lambdas): the paper's eight lambdas 10 + their index in this list (so the
# paper's list draws the same noise whatever else is listed), any other lambda 100 + round(1000 lambda).
PAPER_LAMBDAS = (0.0, 0.194, 0.274, 0.434, 0.613, 0.867, 1.171, 1.939)


def lambda_seed_offset(lam: float) -> int:
    key = round(float(lam), 6)
    return 10 + PAPER_LAMBDAS.index(key) if key in PAPER_LAMBDAS else 100 + int(round(1000 * key))


# ---- policies --------------------------------------------------------------------------------
@dataclass
class PolicyEntry:
    """One controller under evaluation: label, meta and a factory binding it to an env."""

    spec: str
    label: str
    meta: dict
    make: Callable  # make(env, kind=None) -> policy
    is_baseline: bool = False
    extra: dict = field(default_factory=dict)


def load_learned(spec: str, device):
    """mmtorchrl.load_policy, imported lazily so the baselines work without the training stack."""
    try:
        from mmtorchrl.agents.checkpoint import load_policy
    except ImportError as e:
        raise ConfigError(f"policy {shown(spec)}: mmtorchrl.load_policy is unavailable ({e}); "
                          "use a baseline: baseline[:kind][@motor[_R<r>]]") from None
    return load_policy(spec, device)


def motor_label(motor: str, R) -> str:
    return f"rotor R={R:g}" if motor == "rotor" else motor.replace("_", "-")


def resolve_policy(spec, device="cpu", default_motor: str = "full_control", baseline_params=None,
                   dp_params=None) -> PolicyEntry:
    """dp_params: DPSettings fields overriding the task's default table of `baseline:dp`."""
    spec = str(spec)
    if spec.startswith("baseline"):
        kind, motor, R = parse_baseline(spec)
        motor = motor or default_motor
        R = DEFAULT_R[motor] if R is None else R
        params = dict(baseline_params or {})
        meta = dict(motor=motor, R=R, world=None, task=None, W=30, lam=None, kind="baseline")

        def make(env, kind_override=None, _kind=kind):
            k = kind_override or _kind
            dp = None
            if k == "dp" and dp_params:
                from mmtorchrl.controllers.dp import DPSettings

                dp = DPSettings.resolve(env.task.name, env.params, **dp_params)
            return make_baseline(env, k, dp_settings=dp, **params)

        label = f"{motor_label(motor, R)} ({dict(dp='DP', explorer='explorer').get(kind, 'baseline')})"
        return PolicyEntry(spec, label, meta, make, True, dict(kind=kind))
    policy = load_learned(spec, device)
    meta = dict(getattr(policy, "meta", {}) or {})
    if meta.get("motor") is None:
        raise ConfigError(f"policy {shown(spec)}: has no meta['motor']; cannot build an env for it")
    if meta.get("R") is None:
        meta["R"] = DEFAULT_R[meta["motor"]]
    parts = os.path.normpath(spec).split(os.sep)
    name = os.path.splitext(parts[-1])[0] or spec
    if name in ("last", "best") and len(parts) >= 3:  # <run dir>/checkpoints/last.pt: name it by the run
        name = f"{parts[-3]}/{name}"
    return PolicyEntry(spec, f"{motor_label(meta['motor'], meta['R'])} ({name})", meta,
                       lambda env, kind_override=None: policy, extra=dict(net=getattr(policy, "net", None)))


def resolve_policies(specs, device="cpu", baseline_params=None, dp_params=None) -> list:
    if isinstance(specs, str):
        specs = [specs]
    if not isinstance(specs, (list, tuple)) or not all(isinstance(s, str) for s in specs):
        raise ConfigError(f"policies: must be a list of policies (checkpoint paths, pretrained names or "
                          f"baseline[:kind][@motor[_R<r>]]), got {shown(specs)}")
    from mmtorchrl.controllers.dp import DPSettings
    from mmtorchrl.controllers.params import BaselineParams

    check_given(DPSettings, dp_params or {}, "dp")
    check_given(BaselineParams, baseline_params or {}, "baseline")
    twice = sorted({str(s) for s in specs if list(map(str, specs)).count(str(s)) > 1})
    if twice:
        raise ConfigError(f"policies: {shown(twice[0])} is listed more than once; give each policy once")
    entries = []
    for i, spec in enumerate(specs):
        try:
            entries.append(resolve_policy(spec, device, baseline_params=baseline_params, dp_params=dp_params))
        except ConfigError as exc:
            raise ConfigError(f"policies[{i}]: {exc}") from None
        except OSError as exc:  # a path the system refuses (a name over 255 characters, no permission)
            raise ConfigError(f"policies[{i}]: {shown(spec)} cannot be read ({exc.strerror}); give a checkpoint "
                              f"path, a pretrained name or baseline[:kind][@motor[_R<r>]]") from None
    if not entries:
        raise ConfigError("policies: give at least one policy (a checkpoint, a pretrained name or baseline[...])")
    labels = [e.label for e in entries]
    for e in entries:  # disambiguate duplicate labels
        if labels.count(e.label) > 1:
            e.label = f"{e.label} [{e.spec}]"
    return entries


# ---- rollouts --------------------------------------------------------------------------------
@dataclass
class Settings:
    device: str = "cpu"
    seed: int = 0
    progress: bool = True
    backend: str = "auto"
    baseline_params: dict = field(default_factory=dict)  # of every baseline a protocol adds (generalisation)


def make_env_for(entry: PolicyEntry, st: Settings, n: int, world="free_space", task="navigation",
                 periodic=False, lam=None, brownian=True, T_c=5.0, seed_offset=0, world_options=None) -> MotorEnv:
    m = entry.meta
    return MotorEnv(motor=m["motor"], R=m["R"], world=world, task=task, num_envs=int(n), lam=lam,
                    brownian=brownian, max_steps=None, device=st.device, seed=st.seed + seed_offset,
                    periodic=periodic, sensor_size=int(m.get("W") or 30), T_c=T_c, backend=st.backend,
                    world_options=world_options)


class PeriodOccupancy:
    """Where in one period of a periodic channel the motors spend their time: control steps per
    cell (x row, y column mod period), accumulated at every step of a rollout (pass it as on_step).
    A cell is the pixel the motor's centre is nearest to (pixel (i, j) is centred at (x, y) = (i, j))."""

    def __init__(self, width: int, period: int, device="cpu"):
        self.width, self.period = int(width), int(period)
        self.counts = torch.zeros(self.width, self.period, dtype=torch.float64, device=device)

    def __call__(self, k, td, d=None):
        p = td.get("pose")
        i = torch.floor(p[:, 0] + 0.5).long().clamp(0, self.width - 1)
        j = torch.remainder(torch.floor(p[:, 1] + 0.5).long(), self.period)
        self.counts.index_put_((i, j), torch.ones_like(p[:, 0], dtype=torch.float64), accumulate=True)

    def time_per_column(self, t_c: float, distance: float) -> torch.Tensor:
        """(period,) tau spent in each column per period travelled, given the total distance travelled
        along y by all motors: its sum is the time per period, period / (mean speed along y). NaN where
        the motors made no net progress (no period travelled)."""
        if not float(distance) > 0:
            return torch.full((self.period,), float("nan"), dtype=torch.float64)
        return (self.counts.sum(0) * float(t_c) / (float(distance) / self.period)).cpu()


def write_csv(path, header, rows):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path


def _f(x):
    return float(f"{float(x):.6g}")


def _truncate_at_arrival(poses, first_arrival, times):
    """Per-motor (T_i, 3) arrays ending at the first arrival (the episode end of a navigation task)."""
    out = []
    for i in range(poses.shape[1]):
        t = first_arrival[i]
        end = poses.shape[0] if torch.isnan(t) else int(torch.searchsorted(times, t).item()) + 1
        out.append(poses[:end, i])
    return out


# ---- protocols -------------------------------------------------------------------------------
@torch.no_grad()
def actions_at(entry: PolicyEntry, st: Settings, goals: torch.Tensor) -> torch.Tensor:
    """Deterministic actions (n, action_dim) of a motor at (0, 0), theta = 0, for each target in goals (n, 2)."""
    env = make_env_for(entry, st, goals.shape[0], task=entry.meta.get("task") or "navigation")
    td = start_state(env, torch.zeros(3), goals.to(env.device))
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        return entry.make(env)(td).get("action").cpu()


def policy_maps(entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Fig. 2: actions of a motor at (0, 0), theta = 0, over a grid of target positions."""
    ext, pts = float(cfg.extent), int(cfg.points)
    xs = torch.linspace(-ext, ext, pts)
    gx, gy = torch.meshgrid(xs, xs, indexing="ij")
    goals = torch.stack([gx, gy], -1).reshape(-1, 2)
    res, maps, rows = {}, [], []
    for e in entries:
        act = actions_at(e, st, goals).reshape(pts, pts, -1)
        names = ACTION_NAMES[e.meta["motor"]]
        maps.append((e.label, names, act))
        for k, name in enumerate(names):
            res.setdefault(f"fig2_policy_map_{name[0]}", {})[e.label] = summary(act[..., k], unit="normalised")
        for i in range(pts):
            for j in range(pts):
                rows.append([e.label, _f(xs[i]), _f(xs[j])] + [_f(a) for a in act[i, j]])
    write_csv(os.path.join(out, "policy_maps.csv"), ["policy", "target_x", "target_y", "action_0", "action_1"], rows)
    figures.policy_maps(maps, xs, os.path.join(out, "fig2_policy_maps.png"), writer)
    return res


@torch.no_grad()
def steering(entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Steering law: the action of a motor at (0, 0), theta = 0, for a target at `distance` (default the
    30a projection radius: what every farther target looks like, the transport regime) at heading
    errors phi over [-pi, pi]. The free-space physics is mirror-symmetric, so an ideal law is too
    (w'(-phi) = -w'(phi), v'(-phi) = v'(phi)); `steering_asymmetry` is |a(phi) - mirror(a(-phi))| / 2
    per phi (0 for a symmetric policy such as the baselines or a policy shipped with `--mirror`)."""
    pts, dist = int(cfg.points), float(cfg.distance)
    phis = torch.linspace(-torch.pi, torch.pi, pts)  # symmetric about 0: flip(0) maps phi to -phi
    goals = dist * torch.stack([torch.cos(phis), torch.sin(phis)], -1)
    res, laws, rows = {}, [], []
    for e in entries:
        act = actions_at(e, st, goals)
        motor = e.meta["motor"]
        names = ACTION_NAMES[motor]
        laws.append((e.label, names, act))
        asym = (act - mirror_action(motor, act.flip(0))).abs().amax(-1) / 2
        res.setdefault("steering_asymmetry", {})[e.label] = summary(asym, unit="normalised")
        rows += [[e.label, _f(p)] + [_f(a) for a in act[i]] for i, p in enumerate(phis)]
    write_csv(os.path.join(out, "steering.csv"), ["policy", "phi", "action_0", "action_1"], rows)
    figures.steering_laws(laws, phis, dist, os.path.join(out, "steering_law.png"), writer)
    return res


@torch.no_grad()
def local(entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Fig. 3: trajectories to nearby targets with and without Brownian motion (a-e), and
    motor-target distance vs time for a target 10a ahead (f: no noise, g: noise)."""
    res = {}
    steps = steps_for(cfg.duration)
    panels = []
    for e in entries:
        targets = cfg.targets_translator if e.meta["motor"] == "translator" else cfg.targets
        targets = torch.tensor([list(t) for t in targets], dtype=torch.float32)
        row = {}
        for noise in (False, True):
            env = make_env_for(e, st, len(targets), task="localization", brownian=noise, seed_offset=1)
            td = start_state(env, torch.zeros(3), targets.to(env.device))
            r = rollout(env, e.make(env), td, steps, desc=f"local {e.label}", progress=st.progress)
            row[noise] = r["poses"]
        panels.append((e.label, targets, row))
    figures.local_trajectories(panels, os.path.join(out, "fig3ae_local_trajectories.png"), writer)
    if cfg.get("animation", True):
        figures.animate_trajectories(panels, os.path.join(out, "fig3_local_trajectories.gif"),
                                     frames=int(cfg.get("animation_frames", 50)))
    # distance vs time, target 10a ahead
    ahead = torch.tensor([[float(cfg.ahead_distance), 0.0]])
    n = int(cfg.runs)
    dsteps = steps_for(cfg.distance_duration)
    curves, rows = [], []
    t_ss = float(cfg.steady_from)
    for e in entries:
        for noise in (False, True):
            env = make_env_for(e, st, n, task="localization", brownian=noise, seed_offset=2)
            td = start_state(env, torch.zeros(3), ahead.to(env.device))
            r = rollout(env, e.make(env), td, dsteps, desc=f"distance {e.label}", progress=st.progress)
            dist = (r["poses"][:, :, :2] - ahead).norm(dim=-1)  # (T, n)
            key = "noise" if noise else "no_noise"
            res.setdefault(f"fig3_first_arrival_{key}", {})[e.label] = arrival_summary(
                r["first_arrival"], dsteps * env.params.t_c, unit="tau")
            ss = dist[r["times"] >= t_ss]
            res.setdefault(f"fig3_steady_distance_{key}", {})[e.label] = summary(ss.mean(0), unit="a",
                                                                                  from_tau=t_ss)
            curves.append((e.label, noise, r["times"], dist))
            mean = dist.mean(1)
            rows += [[e.label, int(noise), _f(t), _f(m), _f(dist[k, 0])] for k, (t, m) in
                     enumerate(zip(r["times"], mean))]
    write_csv(os.path.join(out, "distance_vs_time.csv"),
              ["policy", "brownian", "time_tau", "mean_distance_a", "run0_distance_a"], rows)
    figures.distance_vs_time(curves, os.path.join(out, "fig3fg_distance_vs_time.png"), writer)
    return res


@torch.no_grad()
def free_space(entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Fig. 4a,b: n runs from (0,0,0) towards (1000,0) for `duration`; transport = mean displacement
    along the target direction / (t v_max)."""
    res, curves, trajs, rows = {}, [], [], []
    n, steps = int(cfg.runs), steps_for(cfg.duration)
    goal = torch.tensor([list(cfg.goal)], dtype=torch.float32)
    u = goal[0] / goal[0].norm()
    for e in entries:
        env = make_env_for(e, st, n, seed_offset=3)
        td = start_state(env, torch.zeros(3), goal.to(env.device))
        r = rollout(env, e.make(env), td, steps, record_every=int(cfg.record_every), desc=f"transport {e.label}",
                    progress=st.progress)
        along = r["poses"][:, :, :2] @ u  # (T, n)
        T = r["times"][-1].item()
        v = env.params.v_max
        res.setdefault("fig4b_transport", {})[e.label] = summary(along[-1] / (T * v), unit="v_max")
        curves.append((e.label, r["times"], along))
        trajs.append((e.label, r["poses"][:, : int(cfg.show)]))
        rows += [[e.label, _f(t), _f(a.mean()), _f(a.std())] for t, a in zip(r["times"], along)]
    write_csv(os.path.join(out, "free_space_transport.csv"), ["policy", "time_tau", "mean_distance_a", "std_a"], rows)
    figures.transport(curves, os.path.join(out, "fig4b_transport.png"), writer, v_max=20.0,
                      title="free-space transport towards (1000, 0)", tag="fig4b_transport")
    figures.trajectory_panels(trajs, None, os.path.join(out, "fig4a_trajectories.png"), writer, tag="fig4a",
                              single=True)
    return res


@torch.no_grad()
def localization(entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Fig. 4c: steady-state localization error sigma = <|r - r_T|> vs lambda (localization task)."""
    res, rows, curves = {}, [], []
    n, steps = int(cfg.runs), steps_for(cfg.duration)
    warm = steps_for(cfg.warmup)
    goal = torch.tensor([list(cfg.goal)], dtype=torch.float32)
    for e in entries:
        sig_mean, sig_ci = [], []
        for lam in cfg.lambdas:
            env = make_env_for(e, st, n, task="localization", lam=float(lam), seed_offset=lambda_seed_offset(lam))
            td = start_state(env, torch.zeros(3), goal.to(env.device))
            acc = torch.zeros(n, device=env.device)

            def on_step(k, td, d, acc=acc):
                if k >= warm:
                    acc.add_(d)

            rollout(env, e.make(env), td, warm + steps, record_every=None, on_step=on_step,
                    desc=f"sigma {e.label} lam={lam}", progress=st.progress)
            sigma = (acc / steps).cpu()
            s = summary(sigma, unit="a", lam=float(lam), steady_tau=float(cfg.duration))
            res.setdefault("fig4c_sigma_vs_lambda", {}).setdefault(e.label, []).append(s)
            sig_mean.append(s["mean"])
            sig_ci.append(s["ci95"])
            rows += [[e.label, _f(lam), i, _f(x)] for i, x in enumerate(sigma)]
        curves.append((e.label, [float(x) for x in cfg.lambdas], sig_mean, sig_ci))
    write_csv(os.path.join(out, "sigma_vs_lambda.csv"), ["policy", "lambda", "run", "sigma_a"], rows)
    figures.sigma_vs_lambda(curves, os.path.join(out, "fig4c_sigma_vs_lambda.png"), writer)
    return res


def _note_if_blind(entry: PolicyEntry, worlds) -> bool:
    """One stderr line when a learned policy whose network ignores the sensor (a free-space
    recipe's `mlp` encoder) runs in a world with obstacles: it cannot see the walls. Returns
    whether it printed."""
    net = entry.extra.get("net")  # a learned policy's NetConfig (resolve_policy); baselines have none
    if net is None or net.uses_sensor:
        return False
    print(f"note: {entry.label} has no sensor input (trained on world={entry.meta.get('world')}, "
          f"agent.encoder={net.encoder}): in {', '.join(worlds)} it cannot see the walls", file=sys.stderr)
    return True


@torch.no_grad()
def channels(entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Fig. 5: trajectories in the finite square and cross channels (a-d: (14,5,0) -> (14,105) /
    (14,115)), transport in the unbounded (periodic) channels (e), first-passage times (14,5,0) ->
    (14,105) in both finite channels (f: the same 100a course)."""
    res, rows, fp_rows, period_rows = {}, [], [], []
    worlds = list(cfg.worlds)
    unknown = [w for w in worlds if w not in CHANNEL_GOALS]
    if unknown or not worlds:
        raise ConfigError(f"evaluate.channels.worlds: {unknown or worlds}; allowed: {', '.join(CHANNEL_GOALS)}")
    start = torch.tensor([list(cfg.start)], dtype=torch.float32)
    traj_panels, curves, hists = [], {w: [] for w in worlds}, []
    periods = {w: [] for w in worlds}  # (label, time per column, occupancy) in one period of the unbounded channel
    period_maps = {}  # world -> the obstacle map of that period
    for e in entries:
        _note_if_blind(e, worlds)
        per_world = {}
        for world in worlds:
            goal = torch.tensor([CHANNEL_GOALS[world]])
            fp_goal = torch.tensor([FIRST_PASSAGE_GOAL])
            wi = CHANNEL_SEED_INDEX[world]
            # first passage in the finite channel; where the trajectory test has the same target
            # (square) its first runs are the trajectories drawn
            n = int(cfg.first_passage_runs)
            env = make_env_for(e, st, n, world=world, seed_offset=20 + wi)
            td = start_state(env, start, fp_goal.to(env.device))
            r = rollout(env, e.make(env), td, steps_for(cfg.first_passage_max), stop_on_arrival=True,
                        desc=f"first passage {e.label} {world}", progress=st.progress)
            fa = r["first_arrival"]
            res.setdefault(f"fig5f_first_passage_{world}", {})[e.label] = arrival_summary(
                fa, float(cfg.first_passage_max), unit="tau", max_tau=float(cfg.first_passage_max))
            fp_rows += [[e.label, world, i, _f(x)] for i, x in enumerate(fa)]
            hists.append((e.label, world, fa))
            k, shown = int(cfg.show), r
            if CHANNEL_GOALS[world] != FIRST_PASSAGE_GOAL:  # cross: the trajectory test runs to (14,115)
                tenv = make_env_for(e, st, k, world=world, seed_offset=50 + wi)
                shown = rollout(tenv, e.make(tenv), start_state(tenv, start, goal.to(tenv.device)),
                                steps_for(cfg.first_passage_max), stop_on_arrival=True,
                                desc=f"trajectories {e.label} {world}", progress=st.progress)
            per_world[world] = (env.obstacle_map.cpu(), _truncate_at_arrival(
                shown["poses"][:, :k], shown["first_arrival"][:k], shown["times"]), goal)
            # transport in the unbounded channel
            n = int(cfg.transport_runs)
            env = make_env_for(e, st, n, world=world, periodic=True, seed_offset=30 + wi)
            far = torch.tensor([[start[0, 0], start[0, 1] + float(cfg.transport_goal_distance)]])
            td = start_state(env, start, far.to(env.device))
            occ = PeriodOccupancy(*env.obstacle_map.shape, device=env.device)
            r = rollout(env, e.make(env), td, steps_for(cfg.transport_duration), record_every=int(cfg.record_every),
                        desc=f"channel transport {e.label} {world}", progress=st.progress, on_step=occ)
            along = r["poses"][:, :, 1] - start[0, 1]
            per_col = occ.time_per_column(env.params.t_c, float(along[-1].sum()))
            periods[world].append((e.label, per_col, occ.counts.cpu()))
            period_maps[world] = env.obstacle_map.cpu()
            period_rows += [[e.label, world, c, _f(t)] for c, t in enumerate(per_col)]
            T = r["times"][-1].item()
            res.setdefault(f"fig5e_transport_{world}", {})[e.label] = summary(along[-1] / (T * env.params.v_max),
                                                                               unit="v_max")
            curves[world].append((e.label, r["times"], along))
            rows += [[e.label, world, _f(t), _f(a.mean()), _f(a.std())] for t, a in zip(r["times"], along)]
        traj_panels.append((e.label, per_world))
    write_csv(os.path.join(out, "channel_transport.csv"), ["policy", "world", "time_tau", "mean_distance_a", "std_a"],
              rows)
    write_csv(os.path.join(out, "first_passage.csv"), ["policy", "world", "run", "first_passage_tau"], fp_rows)
    write_csv(os.path.join(out, "channel_period.csv"), ["policy", "world", "column", "tau_per_period"], period_rows)
    figures.channel_trajectories(traj_panels, worlds, os.path.join(out, "fig5ad_channel_trajectories.png"), writer)
    figures.channel_transport(curves, os.path.join(out, "fig5e_channel_transport.png"), writer)
    figures.first_passage(hists, worlds, os.path.join(out, "fig5f_first_passage.png"), writer,
                          bins=int(cfg.bins))
    figures.channel_period(periods, period_maps, os.path.join(out, "fig5g_channel_period.png"), writer)
    return res


@torch.no_grad()
def timed_arrival(entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Fig. 6: (0,0,0) -> (20,20) with arrival constraint T_c. Baselines run unconstrained (steer)
    and constrained (timed); a learned policy is constrained if it was trained on timed_arrival."""
    res, rows, hists, trajs = {}, [], [], []
    n, steps = int(cfg.runs), steps_for(cfg.max_duration)
    T_c = float(cfg.T_c)
    goal = torch.tensor([list(cfg.goal)], dtype=torch.float32)
    for e in entries:
        if e.is_baseline and e.extra.get("kind") == "auto":
            variants = [("unconstrained", "steer"), ("constrained", "timed")]
        elif e.is_baseline:  # an explicit kind runs as given
            variants = [("constrained" if e.extra["kind"] in ("timed", "dp") else "unconstrained", e.extra["kind"])]
        else:
            variants = [("constrained" if e.meta.get("task") == "timed_arrival" else "unconstrained", None)]
        for name, kind in variants:
            env = make_env_for(e, st, n, task="timed_arrival", T_c=T_c, seed_offset=40)
            td = start_state(env, torch.zeros(3), goal.to(env.device))
            pol = e.make(env, kind) if kind else e.make(env)
            r = rollout(env, pol, td, steps, stop_on_arrival=True, desc=f"timed {e.label} {name}",
                        progress=st.progress)
            fa = r["first_arrival"]
            ok = ~torch.isnan(fa)
            early = int((fa[ok] < T_c - 1e-6).sum())
            window = float(cfg.get("window", 1.0))  # "in_window": arrived within [T_c, T_c + window]
            in_window = int(((fa[ok] >= T_c - 1e-6) & (fa[ok] <= T_c + window + 1e-6)).sum())
            label = f"{e.label} {name}"
            res.setdefault("fig6d_arrival_time", {})[label] = arrival_summary(
                fa, steps * env.params.t_c, unit="tau", T_c=T_c, early=proportion(early, n),
                on_time=proportion(int(ok.sum()) - early, n), in_window=proportion(in_window, n, window=window))
            rows += [[e.label, name, i, _f(x)] for i, x in enumerate(fa)]
            hists.append((e.label, name, fa))
            if name == "constrained":
                trajs.append((label, _truncate_at_arrival(r["poses"][:, : int(cfg.show)], fa[: int(cfg.show)],
                                                          r["times"])))
    write_csv(os.path.join(out, "arrival_times.csv"), ["policy", "variant", "run", "arrival_tau"], rows)
    figures.trajectory_panels(trajs, None, os.path.join(out, "fig6ac_timed_trajectories.png"), writer, tag="fig6ac",
                              targets=goal)
    figures.arrival_histograms(hists, T_c, os.path.join(out, "fig6d_arrival_histograms.png"), writer,
                               bins=int(cfg.bins))
    return res

# ---- generalisation: maps no training saw (mmtorchrl/eval/splits.py) ---------------------------
@dataclass
class BenchMap:
    """One map of the generalisation benchmark: its family, its name there, the env's world (and
    options), the start (x, y) and goal (x, y) of its runs, and the noise seed offset of its runs."""

    family: str
    name: str
    world: str
    options: dict | None
    start: tuple
    goal: tuple
    seed_offset: int


def generalisation_maps(cfg, st: Settings) -> list:
    """The maps of evaluate.generalisation: per family in `families` the first `maps` seeds of
    `split`, then each map of `fixed`. Generated maps and map files run from `endpoints` (nearest the
    middle of the sides y = 0 and y = W - 1, joined by a path where a motor fits); the channels run
    Fig. 5f's course (14, 5) -> (14, 105). Noise seeds are offset by the map, not its position in
    the lists: 100000 (family index + 1) + seed for a generated map, 1000 + the fixed map's index
    in splits.CHANNEL_WORLDS + splits.CHIP_MAPS (2000 for any other file)."""
    from mmtorchrl.envs.worlds import generated_map
    from mmtorchrl.eval import splits
    from mmtorchrl.physics.generators import MapSettings, endpoints, prepared
    from mmtorchrl.physics.maps import load_map

    splits.check_settings(cfg)
    out = []
    for family in cfg.families:
        fi = splits.FAMILIES.index(family)
        for seed in splits.split_seeds(str(cfg.split), int(cfg.maps)):
            omap = generated_map(MapSettings(family=family, seed=seed), False, 30, torch.device(st.device))  # as the envs ask
            start, goal = endpoints(omap.grid.cpu().numpy(), omap.to("cpu"))
            out.append(BenchMap(family, str(seed), "random", dict(family=family, seed=seed), start, goal,
                                100_000 * (fi + 1) + seed))
    known = splits.CHANNEL_WORLDS + splits.CHIP_MAPS
    for name in map(str, cfg.fixed):
        world, label = splits.fixed_world(name), splits.fixed_label(name)
        offset = 1000 + known.index(name) if name in known else 2000
        if world in splits.CHANNEL_WORLDS:
            ends = (float(cfg.channel_start[0]), float(cfg.channel_start[1])), FIRST_PASSAGE_GOAL
        else:
            ends = endpoints(load_map(world), prepared(load_map(world)))
            if ends is None:
                raise ConfigError(f"evaluate.generalisation.fixed: {shown(name)} has no path where a motor fits "
                                  f"(2a from every obstacle pixel) from its side y = 0 to its side y = W - 1; "
                                  f"allowed: a map with a way in at y = 0 and a way out at the last column")
        out.append(BenchMap(label, label, world, None, *ends, offset))
    return out


def generalisation_entries(entries, cfg, st: Settings) -> tuple[list, dict]:
    """`entries`, the shipped channel policies of cfg.channel_policies not among them, and for each
    motor (and R) the full-map geodesic planner the times are compared with: a baseline of kind auto
    or planner already listed (auto is the planner in maps), else baseline:planner@<motor> added.
    Returns (entries, {(motor, R): planner entry})."""
    given = {e.spec for e in entries}
    extra = [str(s) for s in cfg.channel_policies if str(s) not in given]
    out = list(entries) + (resolve_policies(extra, st.device, baseline_params=st.baseline_params) if extra else [])
    ref = {}
    for e in out:
        if e.is_baseline and e.extra.get("kind") in ("auto", "planner"):
            ref.setdefault((e.meta["motor"], e.meta["R"]), e)
    for motor, R in dict.fromkeys((e.meta["motor"], e.meta["R"]) for e in out):
        if (motor, R) not in ref:
            suffix = "" if R == DEFAULT_R[motor] else f"_R{R:g}"
            e = resolve_policy(f"baseline:planner@{motor}{suffix}", st.device, baseline_params=st.baseline_params)
            e.label = f"{motor_label(motor, R)} (planner)"  # beside a listed steer baseline's "(baseline)"
            out.append(e)
            ref[(motor, R)] = e
    return out, ref


def vs_planner(times, ref_times) -> dict:
    """Arrival time relative to the planner over the pairs (same map, start, goal and noise seed)
    where both arrived: summary of the per-pair ratios t / t_planner, their median, and
    ratio_of_means = sum t / sum t_planner over those pairs."""
    t, r = torch.as_tensor(times, dtype=torch.float64), torch.as_tensor(ref_times, dtype=torch.float64)
    both = ~(torch.isnan(t) | torch.isnan(r))
    ratio = t[both] / r[both]
    return summary(ratio, unit="x planner", pairs=int(t.numel()), median=lower_median(ratio) if both.any() else None,
                   ratio_of_means=float(t[both].sum() / r[both].sum()) if both.any() else None)


@torch.no_grad()
def generalisation(entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Maps no training saw (docs/EVALUATION.md): per family (each generated family of the test split,
    each fixed map), each controller's arrival within `time_limit` from the map's start to its goal
    (fraction with a Wilson CI, mean and median time) and its time relative to the full-map planner
    of its motor on the same pairs and noise. Runs per map: `runs` (generated), `fixed_runs` (fixed);
    run k starts at the heading theta_k = 2 pi k / n - pi. With `show` > 0 each family's figure
    generalisation_<family>.png draws every controller's first `show` runs on each of its maps."""
    maps = generalisation_maps(cfg, st)
    entries, ref = generalisation_entries(entries, cfg, st)
    for e in entries:
        _note_if_blind(e, ["maps with obstacles"])
    steps = steps_for(cfg.time_limit)
    show = int(cfg.show)
    times = {}  # (family, label) -> [(n,) first arrivals per map]
    drawn = {}  # family -> {label: {map name: (grid, trajectories, goal)}}
    rows = []
    for m in maps:
        n = int(cfg.fixed_runs if m.options is None else cfg.runs)
        theta = 2 * torch.pi * torch.arange(n) / n - torch.pi
        start = torch.cat([torch.tensor(m.start).expand(n, 2), theta[:, None]], -1)
        for e in entries:
            env = make_env_for(e, st, n, world=m.world, world_options=m.options, seed_offset=m.seed_offset)
            r = rollout(env, e.make(env), start_state(env, start, torch.tensor(m.goal)), steps,
                        record_every=1 if show else None, stop_on_arrival=True,
                        desc=f"generalisation {e.label} {m.family} {m.name}", progress=st.progress)
            times.setdefault((m.family, e.label), []).append(r["first_arrival"])
            if show:
                drawn.setdefault(m.family, {}).setdefault(e.label, {})[m.name] = (
                    env.obstacle_map.cpu(), _truncate_at_arrival(r["poses"][:, :show], r["first_arrival"][:show],
                                                                 r["times"]), torch.tensor(m.goal))
        for e in entries:
            planner = times[(m.family, ref[(e.meta["motor"], e.meta["R"])].label)][-1]
            rows += [[e.label, m.family, m.name, k, *map(_f, (*m.start, *m.goal)), _f(t), _f(p)]
                     for k, (t, p) in enumerate(zip(times[(m.family, e.label)][-1], planner))]
    res, bars = {}, []
    limit = float(cfg.time_limit)
    for family in dict.fromkeys(m.family for m in maps):
        key = f"generalisation_{family}"
        count = sum(m.family == family for m in maps)
        for e in entries:
            fa = torch.cat(times[(family, e.label)])
            planner = ref[(e.meta["motor"], e.meta["R"])]
            res.setdefault(key, {})[e.label] = arrival_summary(
                fa, limit, unit="tau", max_tau=limit, maps=count, spec=e.spec, planner=planner.label,
                vs_planner=vs_planner(fa, torch.cat(times[(family, planner.label)])))
            bars.append((family, e.label, res[key][e.label]["arrived"]))
    write_csv(os.path.join(out, "generalisation.csv"), ["policy", "family", "map", "run", "start_x", "start_y",
                                                        "goal_x", "goal_y", "arrival_tau", "planner_tau"], rows)
    figures.arrival_by_family(bars, os.path.join(out, "generalisation_arrival.png"), writer, limit)
    for family, panels in drawn.items():
        names = list(dict.fromkeys(m.name for m in maps if m.family == family))
        figures.map_trajectories(list(panels.items()), names, os.path.join(out, f"generalisation_{family}.png"),
                                 writer, tag=f"generalisation_{family}")
    return res


PROTOCOLS = dict(policy_maps=policy_maps, steering=steering, local=local, free_space=free_space,
                 localization=localization, channels=channels, timed_arrival=timed_arrival,
                 generalisation=generalisation)


def run_experiment(name: str, entries, cfg, st: Settings, out: str, writer=None) -> dict:
    """Run one protocol, write its CSV/PNG under `out`, return its figures dict."""
    os.makedirs(out, exist_ok=True)
    return PROTOCOLS[name](entries, cfg, st, out, writer)


__all__ = ["EXPERIMENTS", "PROTOCOLS", "PolicyEntry", "Settings", "experiment_names", "resolve_policies",
           "rollout", "run_experiment"]
