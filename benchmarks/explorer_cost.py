"""What the explorer (baseline:explorer) costs per env step beside the planner it runs on what it has seen:
seconds per step of a batch of motors in generated maps (one map per motor), each controller timed in
the same run from the same reset and printed as a ratio to the planner.

    python benchmarks/explorer_cost.py [--maps 64] [--steps 20] [--threads 1] [--motor full_control]

The world is a stack of --maps generated maps of every family in turn (`world.family=mixed`, the
generalists' training world), one motor per map, as in a demonstration phase of `experiment=maps_<motor>`.
The explorer plans again for every motor whose crop shows a new obstacle; the planner's fields are
computed once per map and goal, so the ratio grows with the number of motors.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from mmtorchrl.cli.common import checked, one_line_main  # noqa: E402
from mmtorchrl.controllers.baselines import make_baseline  # noqa: E402
from mmtorchrl.envs import MotorEnv  # noqa: E402
from mmtorchrl.names import MOTOR_TYPES  # noqa: E402


def seconds_per_step(motor: str, maps: int, steps: int, kind: str) -> float:
    env = MotorEnv(motor, world="random", world_options={"family": "mixed", "maps": maps}, num_envs=maps,
                   max_steps=200, seed=0)
    policy = make_baseline(env, kind)
    td = env.reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        td = env.step(policy(td))["next"]
    return (time.perf_counter() - t0) / steps


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--maps", type=checked("int>=1"), default=64, help="generated maps (>= 4), one motor in each")
    ap.add_argument("--steps", type=checked("int>=1"), default=20)
    ap.add_argument("--threads", type=checked("int>=1"), default=1)
    ap.add_argument("--motor", choices=MOTOR_TYPES, default="full_control")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    out = {kind: seconds_per_step(a.motor, a.maps, a.steps, kind) for kind in ("planner", "explorer")}
    print(f"{a.motor}, {a.maps} motors each in its own generated map (family mixed), {a.steps} steps, "
          f"{a.threads} thread(s)")
    print(f"{'controller':10s} {'s/step':>8s} {'ratio':>6s}")
    for kind, s in out.items():
        print(f"{kind:10s} {s:8.3f} {s / out['planner']:6.1f}")
    return out


if __name__ == "__main__":
    one_line_main(main)
