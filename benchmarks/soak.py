"""Soak: long runs of MotorEnv against walls; no motor may end inside an obstacle, beyond a wall, or
with a non-finite value.

    python benchmarks/soak.py          # 10^6 motor-steps (numba), 2x10^4 (torch) per world x lambda
    python benchmarks/soak.py --steps 30000 --backends numba --worlds random

For every world (the square and cross channels and a seeded random user map), lambda and backend,
MotorEnv steps full-control, rotor and translator motors (a third of the motor-steps each) with
random actions (`action_spec.rand()`, torch seeded with --seed; the env seeded with --seed too),
episodes ending and restarting as a collector's do (`env.step_and_maybe_reset`). After every
control step `mmtorchrl.physics.obstacles.wall_violations` checks every motor's new pose (against
its pose at the start of the step, for the part of the free space), reward and observations, and
every new episode's start. Checked per control step, not per substep: the substep positions never
leave the kernels, and every one they keep has passed the method's own validity test; a motor that
passes through a wall within a step ends the step in another part of the free space, which the
check sees.

The random map (`random_map`): 60x90 px, seeded random discs and rectangles (some one pixel thin),
and a one-pixel wall across it with gaps of one and two pixels, too narrow for a motor: free pixels
connect through them, yet the wall splits the space a motor can reach in two (MotorEnv draws starts
and targets in the larger part), so a motor on the other side has passed through it. It is written
as a .npy file in a temporary directory and loaded as `world=<path>`, the way a user's map is.

Columns: motor-steps checked; "at wall": motor-steps that ended with clearance below the 2.5a
force cut-off (`ObstacleMap.clearance_at`), i.e. pressed against a wall; the three violation
counts; motor-steps/s over the row's wall time (making the envs, stepping, checking). "kernel":
the wall kernel that ran, from counted calls of `channel_step_numba` and `obstacle_substeps_torch`;
one other than the backend asked for is a failure. Exit status 1 on any failure; each violation
is printed with what reproduces it.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tempfile
import time
import warnings

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from mmtorchrl.cli.common import checked, one_line_main  # noqa: E402
from mmtorchrl.envs import MotorEnv  # noqa: E402
from mmtorchrl.envs.worlds import make_obstacle_map  # noqa: E402
from mmtorchrl.errors import ConfigError  # noqa: E402
from mmtorchrl.physics import obstacles  # noqa: E402
from mmtorchrl.physics.maps import CUTOFF  # noqa: E402
from mmtorchrl.physics.motors import MOTOR_TYPES
from mmtorchrl.physics.obstacles import set_num_threads, wall_violations  # noqa: E402

VALUES = ("reward", "achieved_goal", "desired_goal", "target", "time", "sensor")  # besides the pose
COUNTS = ("inside_obstacle", "beyond_wall", "non_finite")


def random_map(seed: int, shape=(60, 90)) -> np.ndarray:
    """A seeded random user map (1 = obstacle): 8 discs (radius 1-4 px), 8 rectangles (1-10 px a
    side), and a one-pixel wall across the map at a random column with a one- and a two-pixel gap."""
    rng = np.random.default_rng(seed)
    H, W = shape
    m = np.zeros(shape, dtype=np.uint8)
    ii, jj = np.mgrid[0:H, 0:W]
    for _ in range(8):
        ci, cj, r = rng.integers(0, H), rng.integers(0, W), rng.integers(1, 5)
        m[(ii - ci) ** 2 + (jj - cj) ** 2 <= r * r] = 1
    for _ in range(8):
        h, w = rng.integers(1, 11, size=2)
        i0, j0 = rng.integers(0, H - h), rng.integers(0, W - w)
        m[i0:i0 + h, j0:j0 + w] = 1
    col = int(rng.integers(W // 4, 3 * W // 4))
    m[:, col] = 1
    g1, g2 = int(rng.integers(5, H // 2 - 3)), int(rng.integers(H // 2 + 3, H - 7))
    m[g1, col] = 0  # one free pixel
    m[g2:g2 + 2, col] = 0  # two free pixels: still < the 3 a motor needs
    return m


@contextlib.contextmanager
def kernel_calls():
    """Counts calls of the two wall kernels that `channel_step` dispatches to."""
    calls = {"numba": 0, "torch": 0}
    saved = obstacles.channel_step_numba, obstacles.obstacle_substeps_torch

    def counted(name, fn):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return fn(*args, **kwargs)
        return wrapper

    obstacles.channel_step_numba = counted("numba", saved[0])
    obstacles.obstacle_substeps_torch = counted("torch", saved[1])
    try:
        yield calls
    finally:
        obstacles.channel_step_numba, obstacles.obstacle_substeps_torch = saved


def soak(world: str, lam: float, backend: str, motor: str, num_envs: int, env_steps: int, seed: int,
         name: str | None = None, report=print):
    """`env_steps` control steps of `num_envs` motors, every one checked; violations reported under the
    world's `name`. -> (counts, at_wall, kernel calls)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="world: the map's free space is split")
        env = MotorEnv(motor=motor, world=world, num_envs=num_envs, lam=lam, backend=backend, seed=seed)
    omap = env.prepared_map
    torch.manual_seed(seed)
    counts = dict.fromkeys(COUNTS, 0)

    def check(step, td, before=None, rows=None):
        pose = td["pose"] if rows is None else td["pose"][rows]
        values = [td[k] if rows is None else td[k][rows] for k in VALUES if k in td.keys()]
        found = wall_violations(omap, pose, before, values)
        for key, mask in found.items():
            counts[key] += int(mask.sum())
            for i in torch.nonzero(mask).flatten()[:3].tolist():
                env_i = i if rows is None else int(torch.nonzero(rows).flatten()[i])
                report(f"violation {key}: world={name or world} lam={lam} backend={backend} motor={motor} seed={seed} "
                       f"num_envs={num_envs} step={step} env={env_i} pose={pose[i].tolist()}")

    at_wall = 0
    with kernel_calls() as calls:
        td = env.reset()
        check(0, td)  # the first episodes' starts
        for step in range(1, env_steps + 1):
            td["action"] = env.action_spec.rand()
            td, root = env.step_and_maybe_reset(td)
            nxt = td["next"]
            check(step, nxt, before=td["pose"])
            at_wall += int((omap.clearance_at(nxt["pose"][:, :2]) < CUTOFF).sum())
            done = nxt["done"].reshape(-1)
            if done.any():
                check(step, root, rows=done)  # the new episodes' starts
            td = root
    return counts, at_wall, dict(calls)


def check_world(world: str):
    """Refuse a world without walls, or one MotorEnv would refuse, before any run starts."""
    if world == "random":
        return
    if make_obstacle_map(world) is None:
        raise ConfigError(f"--worlds: {world!r} has no walls to soak; allowed: square_channel, cross_channel, "
                          "random, or a .png/.npy map path")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=checked("int>=1"), default=1_000_000,
                    help="motor-steps per world x lambda with the numba backend (default 10^6)")
    ap.add_argument("--torch-steps", type=checked("int>=1"), default=20_000,
                    help="motor-steps per world x lambda with the torch backend (default 2x10^4: its per-substep "
                         "loop, meant for GPUs, runs a few 10^3 motor-steps/s on one CPU core)")
    ap.add_argument("--worlds", nargs="+", default=["square_channel", "cross_channel", "random"],
                    help="square_channel, cross_channel, random (the seeded random map) or a .png/.npy map path")
    ap.add_argument("--lams", type=checked(">=0"), nargs="+", default=[0.18, 1.0, 2.0], help="lambda values")
    ap.add_argument("--backends", nargs="+", choices=["numba", "torch"], default=["numba", "torch"])
    ap.add_argument("--motors", nargs="+", choices=MOTOR_TYPES, default=list(MOTOR_TYPES),
                    help="motor types; the motor-steps are split evenly among them")
    ap.add_argument("--num-envs", type=checked("int>=1"), default=2000, help="motors stepped together")
    ap.add_argument("--seed", type=checked("int>=0"), default=0, help="env, action and random-map seed")
    ap.add_argument("--threads", type=checked("int>=1"), default=1, help="torch and numba threads")
    args = ap.parse_args(argv)
    for world in args.worlds:
        check_world(world)
    set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s), seed {args.seed}, {args.num_envs} motors per env, "
          f"motors {', '.join(args.motors)}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = {w: w for w in args.worlds}
        if "random" in paths:
            paths["random"] = os.path.join(tmp, f"random_map_seed{args.seed}.npy")
            grid = random_map(args.seed)
            np.save(paths["random"], grid)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                parts = make_obstacle_map(paths["random"]).num_regions
            print(f"random map: {grid.shape[0]}x{grid.shape[1]} px, {100 * grid.mean():.0f}% obstacle, "
                  f"{parts} parts a motor cannot cross between")
        print(f"{'world':<15}{'lam':>5}{'backend':>8}{'kernel':>7}{'motor-steps':>12}{'at wall':>10}"
              f"{'inside':>7}{'beyond':>7}{'non-fin':>8}{'motor-steps/s':>14}", flush=True)
        for world in args.worlds:
            for lam in args.lams:
                for backend in args.backends:
                    total = args.steps if backend == "numba" else args.torch_steps
                    env_steps = math.ceil(total / (len(args.motors) * args.num_envs))
                    row = dict(world=world, lam=lam, backend=backend, motor_steps=0, at_wall=0,
                               **dict.fromkeys(COUNTS, 0), calls={"numba": 0, "torch": 0})
                    t0 = time.perf_counter()
                    for motor in args.motors:
                        counts, at_wall, calls = soak(paths[world], lam, backend, motor, args.num_envs, env_steps,
                                                      args.seed, name=world)
                        row["motor_steps"] += env_steps * args.num_envs
                        row["at_wall"] += at_wall
                        for k in COUNTS:
                            row[k] += counts[k]
                        for k in calls:
                            row["calls"][k] += calls[k]
                    row["rate"] = row["motor_steps"] / (time.perf_counter() - t0)
                    other = "torch" if backend == "numba" else "numba"
                    row["kernel"] = backend if row["calls"][backend] and not row["calls"][other] else "WRONG"
                    row["failed"] = row["kernel"] == "WRONG" or any(row[k] for k in COUNTS)
                    rows.append(row)
                    print(f"{world:<15}{lam:>5g}{backend:>8}{row['kernel']:>7}{row['motor_steps']:>12,}"
                          f"{row['at_wall']:>10,}{row['inside_obstacle']:>7}{row['beyond_wall']:>7}"
                          f"{row['non_finite']:>8}{row['rate']:>14,.0f}", flush=True)
    failed = sum(r["failed"] for r in rows)
    print(f"{failed} of {len(rows)} runs failed; to rerun a violation: --worlds <world> --lams <lam> --backends "
          "<backend> --motors <motor> --seed <seed> --num-envs <num_envs> --steps <step x num_envs>"
          if failed else f"all {len(rows)} runs clean")
    return rows


def exit_status(rows) -> int:
    return 1 if any(r["failed"] for r in rows) else 0


if __name__ == "__main__":
    sys.exit(exit_status(one_line_main(main)))
