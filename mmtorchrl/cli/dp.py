"""Solve one DP table and check it against rollouts: `python -m mmtorchrl.cli.dp`."""
from __future__ import annotations

import dataclasses
import math

import torch

from mmtorchrl.cli.common import checked, one_line_main
from mmtorchrl.controllers.dp import TRANSPORT_SETTINGS, DPPolicy, DPSettings
from mmtorchrl.errors import ConfigError
from mmtorchrl.eval.dp_check import transport_check


def main(argv=None):
    """Solve one DP table and check it: the value it predicts at the protocol's start against what
    the controller achieves in the env with fresh noise.

        python -m mmtorchrl.cli.dp --motor rotor --R 5 --task timed_arrival [--spacing 0.25 ...]
        python -m mmtorchrl.cli.dp --motor full_control --task localization --lam 0.194
        python -m mmtorchrl.cli.dp --motor translator --task channel_transport --world cross_channel

    localization: objective "stay" on a +-6a grid at 0.125a (3 tau horizon) unless given, and
    sigma measured as in Fig. 4c (50 tau warm-up, then the mean distance over --duration tau).
    """
    a = _parser().parse_args(argv)
    given = {k: getattr(a, k) for k in DPSettings.__dataclass_fields__ if getattr(a, k) is not None}
    if a.task in ("transport", "channel_transport"):  # fixed noise, 100 runs of its own: say so, never ignore
        for flag, value, default in (("--lam", a.lam, None), ("--goal", a.goal, None), ("--runs", a.runs, 1000),
                                     ("--duration", a.duration, 300.0)):
            if value != default:
                raise ConfigError(f"{flag}: not used by --task {a.task} (the transport DP runs at the default noise "
                                  f"and checks its controller over 100 runs); allowed there: the DP settings, --motor, "
                                  "--R" + (", --world, --headings" if a.task == "channel_transport" else ""))
    if a.task == "channel_transport":
        _channel_transport(a, given)
    elif a.task == "transport":
        s = dataclasses.replace(TRANSPORT_SETTINGS, **given)
        dp, achieved, ci = transport_check(a.motor, a.R, s, runs=100)
        print(f"{a.motor} R={dp.params.R:g} transport: DP ceiling {dp.ceiling:.4f} v_max (360 headings, "
              f"{dp.actions.shape[0]} actions, {s.samples} noise draws); its controller in the env, 100 runs, "
              f"50 tau: {achieved:.4f} +- {ci:.4f}")
    else:
        _grid_task(a, given)


def _parser():
    import argparse

    from mmtorchrl.controllers.dp_channel import CHANNEL_DP_WORLDS

    p = argparse.ArgumentParser(prog="python -m mmtorchrl.cli.dp", description=main.__doc__.split("\n\n")[0])
    p.add_argument("--motor", default="rotor", choices=["full_control", "rotor", "translator"])
    p.add_argument("--R", type=float, default=None)
    p.add_argument("--task", default="timed_arrival",
                   choices=["timed_arrival", "navigation", "localization", "transport", "channel_transport"])
    p.add_argument("--world", default="square_channel", choices=CHANNEL_DP_WORLDS,
                   help="channel_transport: the periodic channel (mmtorchrl.controllers.dp_channel)")
    p.add_argument("--headings", type=int, default=None, help="channel_transport: theta nodes (default 24)")
    p.add_argument("--lam", type=float, default=None, help="disturbance lambda (default: D_t = 1.33)")
    p.add_argument("--duration", type=checked(">0"), default=300.0, help="localization: steady state averaged, tau")
    p.add_argument("--goal", type=checked("finite"), nargs=2, default=None, help="target from (0,0,0); default (20,20) "
                   "for timed_arrival (Fig. 6), (10,0) otherwise (Fig. 3f,g)")
    p.add_argument("--runs", type=checked("int>=1"), default=1000,
                   help="rollouts of the DP's controller (timed_arrival, navigation, localization; the transport "
                        "checks run 100)")
    for f in DPSettings.__dataclass_fields__.values():
        p.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=None,
                       help=f"default {f.default} (timed_arrival) / {getattr(DPSettings.navigation(), f.name)} "
                            f"(navigation) / {getattr(TRANSPORT_SETTINGS, f.name)} (transport)")
    return p


def _channel_transport(a, given):
    import time

    from mmtorchrl.controllers.dp_channel import ChannelDPSettings
    from mmtorchrl.eval.dp_check import channel_transport_check

    kw = {k: v for k, v in given.items() if k in ChannelDPSettings.__dataclass_fields__}
    if a.headings is not None:
        kw["headings"] = a.headings
    cs = ChannelDPSettings(**kw)
    t0 = time.perf_counter()
    dp, achieved, ci = channel_transport_check(a.motor, a.R, a.world, cs, runs=100, progress=True)
    print(f"{a.motor} R={dp.params.R:g} {a.world} transport: DP table's gain {dp.ceiling:.4f} v_max "
          f"({dp.nodes.shape[0]} nodes = {dp.nx} x {dp.ny} x {dp.K}, {dp.actions.shape[0]} actions, {cs.samples} "
          f"draws, {dp.iterations} sweeps, {time.perf_counter() - t0:.0f} s); its controller in the env, "
          f"100 runs, 50 tau from (14, 5, 0): {achieved:.4f} +- {ci:.4f}")


def _grid_task(a, given):
    """timed_arrival, navigation, localization: a table on the (x, y) grid around the target."""
    import time

    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.envs import MotorEnv
    from mmtorchrl.envs.rollout import rollout, start_state, steps_for

    if a.task == "localization":  # "stay" on a fixed grid (the figures in docs/RESULTS.md)
        given = {"half_width": 6.0, "spacing": 0.125, "objective": "stay", **given}
    goal = a.goal or ([20.0, 20.0] if a.task == "timed_arrival" else [10.0, 0.0])
    env = MotorEnv(motor=a.motor, R=a.R, task=a.task, num_envs=a.runs, max_steps=None, seed=12345, lam=a.lam)
    s = DPSettings.resolve(a.task, env.params, **given)
    t0 = time.perf_counter()
    pol = DPPolicy(env, BaselinePolicy(env, "steer"), s, progress=True)
    solve_s = time.perf_counter() - t0
    pred = float(pol.table.predicted_value(torch.tensor([goal]))[0])
    td = start_state(env, torch.zeros(3), torch.tensor(goal))
    print(f"{a.motor} R={env.params.R:g} {a.task} lam={env.params.lam:.3f}, goal {goal}; {s}; solved in {solve_s:.0f} s")
    if a.task == "localization":
        warm, steps = steps_for(50.0), steps_for(a.duration)
        acc = torch.zeros(a.runs)

        def on_step(k, td, d):
            if k >= warm:
                acc.add_(d)

        rollout(env, pol, td, warm + steps, record_every=None, on_step=on_step, progress=False)
        sig = acc / steps
        print(f"sigma = {float(sig.mean()):.3f} a (+- {1.96 * float(sig.std()) / math.sqrt(a.runs):.3f}) over "
              f"{a.runs} motors, {a.duration:g} tau; table's predicted mean distance over its horizon from the "
              f"target itself {-float(pol.table.predicted_value(torch.zeros(1, 2))[0]) / s.horizon:.3f} a")
        return
    first = rollout(env, pol, td, 300, record_every=None, stop_on_arrival=True, progress=False)["first_arrival"]
    ok = ~first.isnan()
    if a.task == "timed_arrival":
        early = float((first[ok] < env.task.T_c - 1e-6).sum()) / a.runs
        win = float(((first[ok] >= env.task.T_c - 1e-6) & (first[ok] <= env.task.T_c + 1 + 1e-6)).sum()) / a.runs
        print(f"predicted P(window) - P(early) = {pred:.3f}; achieved in {a.runs} runs: window {win:.3f}, "
              f"early {early:.3f}, arrived {float(ok.float().mean()):.3f}")
    else:
        print(f"predicted first arrival {-pred:.3f} tau; achieved mean {float(first[ok].mean()):.3f} tau "
              f"(+- {1.96 * float(first[ok].std()) / math.sqrt(int(ok.sum())):.3f}), arrived {float(ok.float().mean()):.3f}")


if __name__ == "__main__":
    one_line_main(main)
