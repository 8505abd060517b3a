"""What a finished training run got: its best.pt measured on a small fixed protocol of its world and
task, beside the paper's figure and the optimum where one is known. train.py prints it (`lines`),
writes it to <run dir>/summary.json and logs it under report/ in the run's logger.

The protocols are the paper's (docs/EVALUATION.md) at smaller sizes and on their own seed, so the
numbers come from noise that neither training's evaluation set (seed 12345) nor evaluate.py (seed 0)
uses:
- free space: transport towards (1000, 0) over 50 tau (Fig. 4b) and the first arrival at a target
  10a ahead with Brownian noise (Fig. 3g, median with its distribution-free interval);
- the square and cross channels: transport in the unbounded channel from (14, 5, 0) (Fig. 5e);
- timed arrival: the fraction arriving within [T_c, T_c + 1 tau] and the fraction early (Fig. 6d).
Other worlds get the training evaluation's success only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from mmtorchrl.envs.rollout import rollout, start_state, steps_for
from mmtorchrl.eval.protocols import PolicyEntry, Settings, make_env_for, motor_label
from mmtorchrl.eval.stats import lower_median, median_ci, proportion, summary

SEED = 2026  # the report's noise: distinct from train.eval.seed (12345) and evaluate.py's seed (0 + offsets)

# The paper's figures (read off its Figs. 3-6) and the optimum: the dynamic program's controller, from
# `python -m mmtorchrl.cli.dp --task transport` (free-space transport) and `--task navigation` (the mean
# first arrival 10a ahead, 1000 runs), docs/RESULTS.md. Keys: (motor, R or None for any R).
PAPER = {
    "transport": {("full_control", None): "~0.85", ("rotor", None): "slightly < 0.85",
                  ("rotor", 5.0): "the rotors' least", ("translator", None): "~0.23"},
    "first_arrival": {("full_control", None): "~0.5", ("rotor", None): "~0.5", ("translator", None): "~4"},
    "channel_transport": {("full_control", None): "~0.65", ("rotor", 1.0): "~0.65", ("rotor", 3.0): "~0.65",
                          ("translator", None): "~0.13"},
}
OPTIMUM = {
    "transport": {("full_control", None): 0.925, ("rotor", 1.0): 0.925, ("rotor", 3.0): 0.914, ("rotor", 5.0): 0.884,
                  ("translator", None): 0.303},
    "first_arrival": {("full_control", None): 0.612, ("rotor", 1.0): 0.664},
}


@dataclass
class ReportSizes:
    """Runs and durations of the report's protocols (small: the report takes seconds on a CPU)."""
    transport_runs: int = 100
    transport_tau: float = 50.0
    arrival_runs: int = 100
    arrival_tau: float = 10.0
    channel_runs: int = 20
    channel_tau: float = 50.0
    timed_runs: int = 200
    timed_tau: float = 10.0


def _lookup(table: dict, motor: str, R: float):
    return table.get((motor, float(R)), table.get((motor, None)))


@torch.no_grad()
def measure(policy, sizes: ReportSizes | None = None, device="cpu", backend="auto", T_c: float = 5.0) -> dict:
    """The report's figures of `policy` (a Policy with meta motor, R, world, task, W; `T_c`: the timed
    task's arrival time); {} for a world without a protocol here."""
    z = sizes or ReportSizes()
    m = dict(policy.meta)
    entry = PolicyEntry("run", "run", m, lambda env, kind=None: policy)
    st = Settings(device=str(device), seed=SEED, progress=False, backend=backend)
    world, task, out = m.get("world"), m.get("task"), {}
    if world == "free_space" and task in ("navigation", "localization"):
        env = make_env_for(entry, st, z.transport_runs, seed_offset=3)
        goal = torch.tensor([[1000.0, 0.0]])
        r = rollout(env, policy, start_state(env, torch.zeros(3), goal.to(env.device)), steps_for(z.transport_tau),
                    record_every=None, progress=False)
        along = r["td"].get("pose")[:, 0].cpu()
        out["transport"] = summary(along / (z.transport_tau * env.params.v_max), unit="v_max",
                                   runs=z.transport_runs, duration_tau=z.transport_tau)
        env = make_env_for(entry, st, z.arrival_runs, task="localization", seed_offset=2)
        ahead = torch.tensor([[10.0, 0.0]])
        r = rollout(env, policy, start_state(env, torch.zeros(3), ahead.to(env.device)), steps_for(z.arrival_tau),
                    record_every=None, stop_on_arrival=True, progress=False)
        fa = r["first_arrival"].numpy()
        never = fa != fa
        times = torch.tensor(fa).nan_to_num(nan=math.inf)  # never arrived: +inf, so the median counts them
        lo, hi = median_ci(times)
        med = lower_median(times)
        arrived = summary(fa)  # the runs that arrived (what the optimum's mean is of)
        out["first_arrival"] = dict(median=med if math.isfinite(med) else None, ci95=[lo, hi], unit="tau",
                                    mean=arrived["mean"], mean_ci95=arrived["ci95"], runs=z.arrival_runs,
                                    cap_tau=z.arrival_tau, never=int(never.sum()))
    elif world in ("square_channel", "cross_channel"):
        env = make_env_for(entry, st, z.channel_runs, world=world, periodic=True, seed_offset=30)
        start = torch.tensor([[14.0, 5.0, 0.0]])
        far = torch.tensor([[14.0, 5.0 + 1000.0]])
        r = rollout(env, policy, start_state(env, start[0], far.to(env.device)), steps_for(z.channel_tau),
                    record_every=None, progress=False)
        along = r["td"].get("pose")[:, 1].cpu() - 5.0
        out["channel_transport"] = summary(along / (z.channel_tau * env.params.v_max), unit="v_max",
                                           runs=z.channel_runs, duration_tau=z.channel_tau)
    elif world == "free_space" and task == "timed_arrival":
        T_c = float(T_c)
        env = make_env_for(entry, st, z.timed_runs, task="timed_arrival", T_c=T_c, seed_offset=40)
        goal = torch.tensor([[20.0, 20.0]])
        r = rollout(env, policy, start_state(env, torch.zeros(3), goal.to(env.device)), steps_for(z.timed_tau),
                    record_every=None, stop_on_arrival=True, progress=False)
        fa = r["first_arrival"]
        ok = ~torch.isnan(fa)
        early = int((fa[ok] < T_c - 1e-6).sum())
        window = int(((fa[ok] >= T_c - 1e-6) & (fa[ok] <= T_c + 1.0 + 1e-6)).sum())
        out["timed_window"] = proportion(window, z.timed_runs, T_c=T_c, window_tau=1.0)
        out["timed_early"] = proportion(early, z.timed_runs, T_c=T_c)
    for key, fig in out.items():
        fig["paper"] = _lookup(PAPER.get(key, {}), m["motor"], m["R"])
        fig["optimum"] = _lookup(OPTIMUM.get(key, {}), m["motor"], m["R"])
    return out


def scalars(figures: dict) -> dict:
    """report/<figure> scalars for a logger (the mean, or the median for first arrival)."""
    out = {}
    for key, fig in figures.items():
        v = fig.get("median") if key == "first_arrival" else fig.get("mean")
        if v is not None:
            out[f"report/{key}"] = float(v)
    return out


def _interval(ci, digits: int) -> str:
    lo, hi = ci
    f = f"{{:.{digits}f}}"
    return f"[{f.format(lo) if lo is not None else '-'}, {f.format(hi) if hi is not None else 'inf'}]"


def _beside(fig: dict, digits: int) -> str:
    parts = [f"paper {fig['paper']}"] if fig.get("paper") else []
    if fig.get("optimum") is not None:
        parts.append(f"optimum {'mean ' if 'median' in fig else ''}{fig['optimum']:.{digits}f}")
    return f"  ({'; '.join(parts)})" if parts else ""


def figure_lines(figures: dict) -> list[str]:
    """One line per measured figure."""
    lines = []
    for key, fig in figures.items():
        if key == "transport":
            lines.append(f"transport towards (1000, 0), {fig['runs']} runs x {fig['duration_tau']:g} tau: "
                         f"{fig['mean']:.3f} v_max {_interval(fig['ci95'], 3)}{_beside(fig, 3)}")
        elif key == "first_arrival":
            med = ("never (half or more)" if fig["median"] is None
                   else f"{fig['median']:.2f} tau {_interval(fig['ci95'], 2)}")
            mean = "" if fig["mean"] is None else f", mean {fig['mean']:.3f} {_interval(fig['mean_ci95'], 3)}"
            never = f", {fig['never']} never within {fig['cap_tau']:g} tau" if fig["never"] else ""
            lines.append(f"first arrival 10a ahead with noise, {fig['runs']} runs: median {med}{mean}{never}"
                         f"{_beside(fig, 3)}")
        elif key == "channel_transport":
            lines.append(f"channel transport from (14, 5, 0), {fig['runs']} runs x {fig['duration_tau']:g} tau: "
                         f"{fig['mean']:.3f} v_max {_interval(fig['ci95'], 3)}{_beside(fig, 3)}")
        elif key == "timed_window":
            lines.append(f"arrived within [T_c, T_c + 1 tau], {fig['n']} runs: {100 * fig['mean']:.1f}% "
                         f"{_interval([100 * c for c in fig['ci95']], 1)}")
        elif key == "timed_early":
            lines.append(f"arrived before T_c: {100 * fig['mean']:.1f}% {_interval([100 * c for c in fig['ci95']], 1)}")
    return lines


def lines(report: dict) -> list[str]:
    """The end-of-run summary (at most 12 lines): what was trained, the evaluation success, the report's
    figures of best.pt, and the next commands to type."""
    m, run = report["meta"], report["run_dir"]
    where = str(m.get("world", "")).replace("_", " ")
    minutes = report["wall_s"] / 60
    out = [f"trained {motor_label(m['motor'], m['R'])}, {where}, task {m.get('task')}: {report['frames']:,} frames "
           f"in {minutes:.1f} min"]
    if report.get("best_eval_success") is not None:
        out.append(f"  evaluation success (train.eval, {report['eval_episodes']} fixed episodes): best "
                   f"{report['best_eval_success']:.2f} ({report['best_actor']} actor, best.pt), final "
                   f"{report['final_eval_success']:.2f}")
    figs = figure_lines(report.get("figures", {}))
    if figs:
        out.append(f"  best.pt on the report's protocol (seed {SEED}):")
        out += [f"    {x}" for x in figs]
    out += ["  next:", f"    tensorboard --logdir {run}"]
    if report.get("evaluate_command"):
        out.append(f"    {report['evaluate_command']}")
    out.append(f"    python -c \"import mmtorchrl; p = mmtorchrl.load_policy('{run}', actor='best')\"")
    out.append(f"  figures in {run}/summary.json")
    return out[:12]


EXPERIMENT_OF = {"free_space": "free_space", "square_channel": "channels", "cross_channel": "channels",
                 "random": "generalisation"}  # generated maps: the held-out maps of every family


def evaluate_command(meta: dict, run_dir: str) -> str | None:
    """The evaluate.py command comparing this run's best.pt with the classical controller of its motor."""
    world, task = meta.get("world"), meta.get("task")
    name = "timed_arrival" if task == "timed_arrival" else EXPERIMENT_OF.get(world)
    if name is None:
        return None
    motor = meta["motor"] + (f"_R{float(meta['R']):g}" if meta["motor"] == "rotor" else "")
    only = f" 'evaluate.channels.worlds=[{world}]'" if name == "channels" else ""  # the run's channel, not both
    return f"python evaluate.py experiment={name} policies='[{run_dir}/checkpoints/best.pt,baseline@{motor}]'{only}"


def report_run(summary: dict, cfg) -> dict:
    """The run's report: its summary's counters, best.pt's figures (`measure`) and the next commands;
    written to <run dir>/summary.json."""
    import json
    from pathlib import Path

    from mmtorchrl.agents.checkpoint import load_policy

    run = str(summary["run_dir"])
    keys = ("frames", "updates", "episodes", "best_eval_success", "final_eval_success", "final_eval_arrival_time",
            "best_actor", "wall_s", "run_dir")
    rep = {k: summary.get(k) for k in keys}
    rep["eval_episodes"] = int(cfg.train.eval.num_episodes)
    best = Path(run) / "checkpoints" / "best.pt"
    rep["meta"] = {"motor": str(cfg.motor.name), "R": float(cfg.motor.R), "world": str(cfg.world.name),
                   "task": str(cfg.task.name)}
    rep["figures"] = {}
    if best.is_file():
        policy = load_policy(best, device=str(cfg.env.device), actor="best")
        rep["meta"] = {k: policy.meta.get(k) for k in ("motor", "R", "world", "task", "W", "lam")}
        rep["figures"] = measure(policy, device=str(cfg.env.device), backend=str(cfg.env.backend),
                                 T_c=float(cfg.task.get("T_c", 5.0) or 5.0))
    rep["evaluate_command"] = evaluate_command(rep["meta"], run)
    (Path(run) / "summary.json").write_text(json.dumps(rep, indent=1, default=float) + "\n")
    return rep


def sweep_line(rep: dict) -> str:
    """One line of a sweep: the run dir's name and its headline figures."""
    figs = rep.get("figures", {})
    parts = [f"{rep['frames']:,} frames"]
    if rep.get("best_eval_success") is not None:
        parts.append(f"success {rep['best_eval_success']:.2f}")
    for key, fig in figs.items():
        v = fig.get("median") if key == "first_arrival" else fig.get("mean")
        parts.append(f"{key} {'-' if v is None else format(v, '.3f')}")
    return f"{rep['run_dir']}: " + ", ".join(parts)
