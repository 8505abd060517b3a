"""Scale on one device: simulator throughput for N = 10^3 ... 10^6 motors, training updates/s, and
the host round-trips (device syncs) of the hot loops.

    python benchmarks/gpu_scale.py --device cuda                 # the full sweep, at most ~5 minutes
    python benchmarks/gpu_scale.py --device cpu --sizes 1000 10000 --updates-batch 64

Sections (each prints one table):
  sim      MotorEnv.step (physics + sensor crop + reward, TensorDict plumbing included) over
           free space and the square channel, for every N in --sizes; motor-steps per second.
           Also env.step_and_maybe_reset with episodes ending (max_steps=100, partial resets), the
           path a collector takes.
  train    The trainer's own objects (mmtorchrl.agents.trainer.Trainer on env.device): a short
           run fills the replay buffer, then Trainer.update() (sample, DDPG loss, two Adam steps,
           priority update, soft target update) is timed; updates per second for each batch size in
           --updates-batch, MLP (free space) and the paper's CNN (square channel).
  syncs    (cuda only) torch.cuda.set_sync_debug_mode("warn") around a few env steps, partial
           resets and updates: every synchronising call is listed with its source line.
Each N gets a time slice of --seconds; an out-of-memory N is reported and skipped.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from collections import Counter

import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from mmtorchrl.cli.common import checked, one_line_main  # noqa: E402
from mmtorchrl.envs import MotorEnv  # noqa: E402
from mmtorchrl.errors import ConfigError  # noqa: E402
from mmtorchrl.physics.obstacles import set_num_threads  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
WORLDS = ("free_space", "square_channel")


def sync(device):
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)


def timed_steps(fn, device, seconds: float, warmup: int = 2, min_reps: int = 3) -> float:
    """Seconds per call of fn (device-synchronised), after `warmup` calls."""
    for _ in range(warmup):
        fn()
    sync(device)
    reps, t0 = 0, time.perf_counter()
    while reps < min_reps or time.perf_counter() - t0 < seconds:
        fn()
        reps += 1
        if reps % 4 == 0:
            sync(device)
    sync(device)
    return (time.perf_counter() - t0) / reps


def _actions(n, device, seed=1):
    g = torch.Generator(device=device).manual_seed(seed)
    return torch.stack([torch.rand(n, generator=g, device=device) * 2 - 1, torch.ones(n, device=device)], -1)


def sim_rate(world: str, n: int, device: str, seconds: float, resets: bool) -> float:
    """Motor-steps per second of MotorEnv.step (resets=False: no episode ends) or of
    step_and_maybe_reset with the default truncation at 100 steps and arrivals (resets=True)."""
    # with resets: targets at up to 5a, so arrivals (and partial resets) happen at every step
    env = MotorEnv(motor="full_control", world=world, num_envs=n, max_steps=100 if resets else None,
                   device=device, seed=0, max_target_distance=5.0 if resets else None)
    td = env.reset()
    action = _actions(n, device)
    state = {"td": td}

    def step():
        cur = state["td"]
        cur.set("action", action)
        if resets:
            _, state["td"] = env.step_and_maybe_reset(cur)
        else:
            nxt = env.step(cur).get("next")
            state["td"] = nxt

    dt = timed_steps(step, device, seconds)
    del env, td, state
    return n / dt


def sim_section(sizes, device, seconds):
    print(f"\n== sim: motor-steps/s on {device_name(device)} (MotorEnv.step; +resets = step_and_maybe_reset) ==")
    print(f"{'N':>10s} " + " ".join(f"{w + s:>26s}" for w in WORLDS for s in ("", " +resets")))
    rows = {}
    for n in sizes:
        cells = []
        for world in WORLDS:
            for resets in (False, True):
                try:
                    r = sim_rate(world, n, device, seconds, resets)
                    cells.append(f"{r:26.3e}")
                    rows[(world, resets, n)] = r
                except torch.cuda.OutOfMemoryError:
                    cells.append(f"{'out of memory':>26s}")
                    rows[(world, resets, n)] = None
                finally:
                    if torch.device(device).type == "cuda":
                        torch.cuda.empty_cache()
        print(f"{n:10d} " + " ".join(cells), flush=True)
    return rows


# ---- training updates ---------------------------------------------------------------------------

def tiny_trainer(world: str, device: str, batch_size: int, num_envs: int, run_dir: str, extra=()):
    """A Trainer on `device` whose replay buffer has been filled by one short run."""
    from hydra import compose, initialize_config_dir

    from mmtorchrl.agents.trainer import Trainer

    fpb = num_envs * 20
    overrides = [f"world={world}", f"env.device={device}", f"env.num_envs={num_envs}",
                 f"collector.frames_per_batch={fpb}", f"collector.total_frames={2 * fpb}",
                 "collector.updates_per_batch=1", f"collector.warmup_transitions={batch_size}",
                 f"agent.batch_size={batch_size}", "train.eval.every_frames=0", "train.logger.backend=none",
                 "train.logger.progress=false", "train.checkpoint.every_frames=0",
                 "train.checkpoint.save_replay=false", "env.max_steps=20", *extra]
    with initialize_config_dir(config_dir=os.path.join(ROOT, "conf"), version_base=None):
        cfg = compose("config", overrides=overrides)
    tr = Trainer(cfg, run_dir=tempfile.mkdtemp(dir=run_dir))  # its own dir: a Trainer never overwrites a run
    tr.run()
    return tr


def train_section(device, batches, num_envs, seconds, extra=()):
    print(f"\n== train: Trainer.update() per second on {device_name(device)} (sample + DDPG loss + Adam + priorities "
          f"+ soft update) ==")
    print(f"{'batch':>8s} {'mlp (free space)':>18s} {'cnn (square channel)':>22s} {'collect frames/s':>18s}")
    out = {}
    with tempfile.TemporaryDirectory() as run_dir:
        for b in batches:
            cells = []
            for world in WORLDS:
                try:
                    tr = tiny_trainer(world, device, b, num_envs, run_dir, extra)
                    rate = 1.0 / timed_steps(tr.update, device, seconds)
                    out[(world, b)] = rate
                    fps = tr.history[-1].get("time/frames_per_s", float("nan"))
                    cells.append(rate)
                    del tr
                except torch.cuda.OutOfMemoryError:
                    cells.append(None)
                    fps = float("nan")
            txt = [f"{c:18.1f}" if c is not None else f"{'out of memory':>18s}" for c in cells]
            print(f"{b:8d} {txt[0]} {txt[1]:>22s} {fps:18.0f}", flush=True)
    return out


# ---- host round-trips ---------------------------------------------------------------------------

def sync_section(device, num_envs):
    """List every synchronising CUDA call in env steps, partial resets and trainer updates."""
    print(f"\n== syncs: host round-trips per call site (torch.cuda.set_sync_debug_mode('warn')) ==")
    found = Counter()

    def record(label, fn, reps=3):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            torch.cuda.set_sync_debug_mode("warn")
            try:
                for _ in range(reps):
                    fn()
            finally:
                torch.cuda.set_sync_debug_mode("default")
        for w in caught:
            if "synchroniz" in str(w.message):
                found[(label, f"{os.path.relpath(w.filename, ROOT)}:{w.lineno}")] += 1

    for world in WORLDS:
        env = MotorEnv(world=world, num_envs=num_envs, device=device, max_steps=100, seed=0, max_target_distance=5.0)
        td = env.reset()
        action = _actions(num_envs, device)
        state = {"td": td}

        def step():
            state["td"].set("action", action)
            state["td"] = env.step(state["td"]).get("next")

        def step_reset():
            state["td"].set("action", action)
            _, state["td"] = env.step_and_maybe_reset(state["td"])

        record(f"{world} env.step", step)
        record(f"{world} step_and_maybe_reset", step_reset)
    with tempfile.TemporaryDirectory() as run_dir:
        tr = tiny_trainer("free_space", device, 64, min(num_envs, 256), run_dir)
        record("Trainer.update", tr.update)
    if not found:
        print("none")
    for (label, where), k in sorted(found.items()):
        print(f"{label:36s} {where:60s} x{k}")
    return found


def device_name(device) -> str:
    d = torch.device(device)
    if d.type == "cuda":
        return f"{torch.cuda.get_device_name(d)}"
    return f"cpu ({torch.get_num_threads()} threads)"


def main(argv=None):
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--sizes", type=checked("int>=1"), nargs="+", default=None,
                    help="motor counts N (default cuda: 1e3 1e4 1e5 1e6; cpu: 1e3 1e4)")
    ap.add_argument("--seconds", type=checked(">0"), default=2.0, help="time slice per measurement")
    ap.add_argument("--updates-batch", type=checked("int>=1"), nargs="+", default=None,
                    help="batch sizes for Trainer.update (default cuda: 64 1024 4096; cpu: 64)")
    ap.add_argument("--train-envs", type=checked("int>=1"), default=None, help="num_envs of the trainer runs (cuda 4096, cpu 64)")
    ap.add_argument("--sections", nargs="+", default=["sim", "train", "syncs"], choices=["sim", "train", "syncs"])
    ap.add_argument("--threads", type=checked("int>=1"), default=None, help="torch and numba threads (cpu)")
    args = ap.parse_args(argv)
    if args.threads:
        set_num_threads(args.threads)  # torch's and numba's (the channel kernels), as the trainer does
    try:
        cuda = torch.device(args.device).type == "cuda"
    except RuntimeError:
        raise ConfigError(f"--device: unknown device {args.device!r}; allowed: cpu, cuda, cuda:N") from None
    if cuda and not torch.cuda.is_available():
        raise ConfigError("--device cuda: no CUDA device visible")
    sizes = args.sizes or ([10**3, 10**4, 10**5, 10**6] if cuda else [10**3, 10**4])
    batches = args.updates_batch or ([64, 1024, 4096] if cuda else [64])
    train_envs = args.train_envs or (4096 if cuda else 64)
    t0 = time.perf_counter()
    print(f"device: {device_name(args.device)}; torch {torch.__version__}", flush=True)
    res = {}
    if "sim" in args.sections:
        res["sim"] = sim_section(sizes, args.device, args.seconds)
    if "train" in args.sections:
        res["train"] = train_section(args.device, batches, train_envs, args.seconds)
    if "syncs" in args.sections and cuda:
        res["syncs"] = sync_section(args.device, 4096)
    elif "syncs" in args.sections and args.sections != ["sim", "train", "syncs"]:
        print("\n== syncs: skipped (host round-trips exist only on a CUDA device) ==")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    return res


if __name__ == "__main__":
    one_line_main(main)
