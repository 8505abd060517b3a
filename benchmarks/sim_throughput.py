"""Simulator throughput: motor control-steps per second, MotorEnv vs a naive reference.

    python benchmarks/sim_throughput.py [--sizes 1 64 1024 16384] [--seconds 1.0] [--device cpu]
    python benchmarks/sim_throughput.py --breakdown [--sizes 1024]   # where one MotorEnv.step goes
    python benchmarks/sim_throughput.py --maps 8 --worlds            # only the per-motor-map block

For each N, in free space and in the square channel (sensor crop included), it times one
MotorEnv.step (physics + sensor + reward) and, in the same run, a naive reference: the
per-substep torch Euler-Maruyama loop (channel: Eq. 7 force, hard-core projection and the torch
sensor gather for every motor at every substep, no short-cuts). "kernels" is the same physics +
sensor + reward work called directly, without TorchRL's EnvBase.step bookkeeping. Figures are
motor control-steps/s and the ratios to the reference.

Per-motor maps (--maps K, default 8; 0 skips): the same figures for a generated world (world=random,
its default settings) with one map for all motors and with K maps, motor i in map i % K, each with its
own reference in the same run (the reference reads each motor's own map too), and the ratio of the
K-map MotorEnv.step rate to the one-map rate.

When N = 1024 is measured, a numpy per-substep free-space loop (the yardstick of the speed targets, quoted
at about 150 k motor-steps/s) is timed in the same run too, and the targets are
printed beside the measured figures both as stated (1.5 M free, 300 k square channel at N = 1024)
and scaled by this run's numpy loop (10x and 2x it), since the speed of this shared VM varies.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from mmtorchrl.cli.common import checked, one_line_main  # noqa: E402
from mmtorchrl.envs import MotorEnv  # noqa: E402
from mmtorchrl.physics import action_to_controls, draw_noise, reference_step, sensor_crop  # noqa: E402
from mmtorchrl.physics.motors import make_motor_params  # noqa: E402
from mmtorchrl.physics.obstacles import obstacle_substeps_torch, set_num_threads  # noqa: E402


def timed(fn, seconds: float, min_reps: int = 2) -> float:
    """Seconds per call (after one warm-up call), repeating until `seconds` have passed."""
    fn()
    reps, t0 = 0, time.perf_counter()
    while reps < min_reps or time.perf_counter() - t0 < seconds:
        fn()
        reps += 1
    return (time.perf_counter() - t0) / reps


def driven_env(world: str, n: int, device: str, world_options: dict | None = None):
    """Full-control env of n motors after reset, with a fixed random turn and full speed as the
    action; also the generator that drew it (the reference draws its noise from it)."""
    env = MotorEnv(motor="full_control", world=world, num_envs=n, max_steps=None, device=device, seed=0,
                   world_options=world_options)
    td = env.reset()
    g = torch.Generator(device=device).manual_seed(1)
    td["action"] = torch.stack([torch.rand(n, generator=g, device=device) * 2 - 1,
                                torch.ones(n, device=device)], -1)
    return env, td, g


def bench(world: str, n: int, seconds: float, device: str, world_options: dict | None = None):
    env, td, g = driven_env(world, n, device, world_options)
    state = {"td": td}

    def ours():
        nxt = env.step(state["td"])["next"]
        nxt["action"] = state["td"]["action"]
        state["td"] = nxt

    t_ours = timed(ours, seconds)

    def kernels():  # the same work without TorchRL's EnvBase.step bookkeeping
        pose = env.physics_step(state["td"]["pose"], state["td"]["action"])
        env.observe(pose)
        env.goal_outcome(pose, state["td"]["desired_goal"], state["td"]["time"])
        state["td"]["pose"] = pose

    t_kernel = timed(kernels, seconds / 2)
    if device == "cuda":
        torch.cuda.synchronize()
    p, omap, index = env.params, env.prepared_map, env.map_index
    w, v = action_to_controls("full_control", td["action"], p.v_max, p.w_max)
    ref_state = {"pose": td["pose"].clone()}

    def reference():
        noise = draw_noise(n, p, generator=g, device=device)
        if omap is None:
            ref_state["pose"] = reference_step(ref_state["pose"], w, v, p, noise)
        else:
            ref_state["pose"] = obstacle_substeps_torch(ref_state["pose"], w, v, p, noise, omap, index=index)
            sensor_crop(omap, ref_state["pose"], env.sensor_size, backend="torch", index=index)

    t_ref = timed(reference, seconds / 2, min_reps=1)
    return n / t_ours, n / t_kernel, n / t_ref


def numpy_step(x, y, th, w, v, p, rng=None, noise=None):
    """The speed targets' yardstick: one control step as a numpy loop over the 100 substeps (float64),
    noise drawn per substep from `rng` (or taken from `noise`, (N, S, 3), for the test)."""
    for k in range(p.n_substeps):
        xi = rng.standard_normal((3, x.shape[0])) if noise is None else noise[:, k, :].T
        c, s = np.cos(th), np.sin(th)
        x = x + v * c * p.dt + p.sigma_r * xi[0]
        y = y + v * s * p.dt + p.sigma_r * xi[1]
        th = th + w * p.dt + p.sigma_theta * xi[2]
    return x, y, th


def numpy_reference(n: int, seconds: float) -> float:
    """Motor control-steps/s of `numpy_step` for n full-control motors (random turn, full speed)."""
    p, rng = make_motor_params("full_control"), np.random.default_rng(0)
    w, v = rng.uniform(-1, 1, n) * p.w_max, np.full(n, p.v_max)
    state = [np.zeros(n), np.zeros(n), np.zeros(n)]

    def run():
        state[:] = numpy_step(*state, w, v, p, rng)

    return n / timed(run, seconds, min_reps=1)


TARGETS = {"free_space": (1.5e6, 10.0), "square_channel": (3.0e5, 2.0)}  # speed targets at N = 1024: absolute, x numpy


def print_targets(rows, numpy_rate: float):
    """The speed targets at N = 1024 beside this run's MotorEnv.step figures: as stated, and scaled
    by this run's numpy loop (the targets quote ~150 k for it, so 1.5 M = 10x and 300 k = 2x)."""
    print(f"numpy per-substep free-space loop, N = 1024: {numpy_rate:,.0f} motor-steps/s (the targets quote ~150 k)")
    out = {}
    for world, n, ours, _kern, _ref in rows:
        if n != 1024 or world not in TARGETS:
            continue
        absolute, times = TARGETS[world]
        scaled = times * numpy_rate
        out[world] = (ours, absolute, scaled)
        print(f"speed target, {world} N = 1024: MotorEnv.step {ours:,.0f} = {ours / numpy_rate:.1f}x numpy; "
              f"stated {absolute:,.0f} {'met' if ours >= absolute else 'missed'}; "
              f"scaled {times:g}x numpy = {scaled:,.0f} {'met' if ours >= scaled else 'missed'}")
    return out


def breakdown(world: str, n: int, seconds: float, device: str):
    """Milliseconds per call of the parts of one MotorEnv.step, each timed on its own: the noise
    draw, the rest of the physics step, the sensor crop, the reward function, the rest of _step
    (tensordict, truncation, the action check) and TorchRL's EnvBase.step bookkeeping around _step."""
    from mmtorchrl.physics.integrators import standard_normal

    env, td, _ = driven_env(world, n, device)
    for _ in range(20):  # motors spread out (in a channel: at the walls)
        nxt = env.step(td)["next"]
        nxt["action"] = td["action"]
        td = nxt
    pose, goal, time_ = td["pose"], td["desired_goal"], td["time"]
    p = env.params
    # free space draws 100 rotational + 2 summed translational normals per motor; a map 3 x 100
    shape = (n, p.n_substeps) if env.prepared_map is None else (n, p.n_substeps, 3)
    def best(fn):  # best of 5 blocks: the parts are differences of timings, so keep each one steady
        return min(timed(fn, seconds / 5) for _ in range(5))

    parts = {
        "noise draw": best(lambda: standard_normal(*shape, generator=env.rng, device=device)),
        "physics step": best(lambda: env.physics_step(pose, td["action"])),
        "sensor crop": best(lambda: env.observe(pose)),
        "reward function": best(lambda: env.goal_outcome(pose, goal, time_)),
        "_step": best(lambda: env._step(td)),
        "step": best(lambda: env.step(td)),
    }
    ms = {k: 1e3 * v for k, v in parts.items()}
    rows = [("noise draw", ms["noise draw"]),
            ("physics without the noise draw", ms["physics step"] - ms["noise draw"]),
            ("sensor crop", ms["sensor crop"]), ("reward function", ms["reward function"]),
            ("rest of MotorEnv._step", ms["_step"] - ms["physics step"] - ms["sensor crop"] - ms["reward function"]),
            ("EnvBase.step bookkeeping", ms["step"] - ms["_step"])]
    print(f"{world}, N = {n}: MotorEnv.step {ms['step']:.3f} ms ({n / parts['step']:,.0f} motor-steps/s)")
    for name, t in rows:
        print(f"  {name:<32}{t:>8.3f} ms {100 * t / ms['step']:>5.0f}%")
    return dict(rows)


HEADER = (f"{'world':<15}{'N':>7}{'MotorEnv.step/s':>17}{'kernels/s':>12}{'reference/s':>13}"
          f"{'env/ref':>9}{'kern/ref':>9}")


def bench_maps(k: int, sizes, seconds: float, device: str):
    """Rows (label, N, MotorEnv.step/s, kernels/s, reference/s) for world=random with one map and with
    k maps (motor i in map i % k), printed with the k-map/one-map ratio of MotorEnv.step."""
    print(f"per-motor maps: world=random (default settings), one map vs world.maps={k}\n{HEADER}")
    rows = []
    for n in sizes:
        one = bench("random", n, seconds, device)
        many = bench("random", n, seconds, device, {"maps": k})
        for label, (ours, kern, ref) in (("random", one), (f"random:{k}", many)):
            rows.append((label, n, ours, kern, ref))
            print(f"{label:<15}{n:>7}{ours:>17,.0f}{kern:>12,.0f}{ref:>13,.0f}{ours / ref:>8.1f}x{kern / ref:>8.1f}x")
        print(f"{'':<15}{n:>7}  {k} maps / one map, MotorEnv.step: {many[0] / one[0]:.2f}x", flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=checked("int>=1"), nargs="+", default=None, help="default 1 64 1024 16384 (--breakdown: 1024)")
    ap.add_argument("--worlds", nargs="*", default=["free_space", "square_channel"],
                    help="worlds to time (free_space, square_channel, cross_channel or a map file)")
    ap.add_argument("--seconds", type=checked(">0"), default=1.0, help="timing budget per measurement")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--breakdown", action="store_true", help="time the parts of one step instead (default N 1024)")
    ap.add_argument("--maps", type=checked("int>=0"), default=8,
                    help="also time world=random with one map and with this many per-motor maps (0: skip)")
    args = ap.parse_args(argv)
    set_num_threads(torch.get_num_threads())  # numba's channel kernels on as many threads as torch, as printed
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, device {args.device}")
    if args.breakdown:
        return [breakdown(w, n, args.seconds, args.device) for w in args.worlds for n in (args.sizes or [1024])]
    rows = []
    if args.worlds:
        print(HEADER)
    for world in args.worlds:
        for n in args.sizes or [1, 64, 1024, 16384]:
            ours, kern, ref = bench(world, n, args.seconds, args.device)
            rows.append((world, n, ours, kern, ref))
            print(f"{world:<15}{n:>7}{ours:>17,.0f}{kern:>12,.0f}{ref:>13,.0f}{ours / ref:>8.1f}x{kern / ref:>8.1f}x",
                  flush=True)
    if any(r[1] == 1024 for r in rows):
        print_targets(rows, numpy_reference(1024, args.seconds))
    if args.maps:
        bench_maps(args.maps, args.sizes or [1, 64, 1024, 16384], args.seconds, args.device)
    return rows


if __name__ == "__main__":
    one_line_main(main)
