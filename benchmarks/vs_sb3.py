"""mmtorchrl vs Stable-Baselines3: DDPG + HER on the same task, hyperparameters and machine.

    pip install -c constraints.txt -e ".[bench]"
    python benchmarks/vs_sb3.py                          # full-control, free space, noise on
    python benchmarks/vs_sb3.py --max-frames 600000 --max-minutes 30 --eval-every 25600
    python benchmarks/vs_sb3.py -- agent.batch_size=256   # Hydra overrides after --, applied to both
    python benchmarks/vs_sb3.py --task square --eval-every 12800 --max-minutes 15   # square channel, cnn_small

Both learners read their hyperparameters from ONE composed Hydra config (conf/): batch size, learning
rate, gamma, tau, network widths (free space: MLP on the local-frame target, agent.mlp_hidden; channel:
the same MLP on the target and mmtorchrl's cnn_small features of the sensor crop),
OU noise (sigma, theta, dt, linear annealing of its scale), parallel motors (env.num_envs), updates per
collected frame (collector.updates_per_batch / frames_per_batch), warm-up, HER ratio and strategy
("future", n_sampled_goal = her_ratio / (1 - her_ratio)), replay capacity in real transitions and
the distance curriculum (mmtorchrl.agents.curriculum.DistanceCurriculum, the same object type
for both). SB3 runs its own DDPG + HerReplayBuffer, unchanged, on the gymnasium wrapper
(mmtorchrl.envs.gym, one MotorEnv per SB3 env in a DummyVecEnv, the usual SB3 set-up); a features
extractor recomputes the local target from (heading, achieved goal, desired goal), so both
networks see the same two inputs and the relabelled goals stay exact. What SB3 cannot match:
prioritized replay (mmtorchrl's default; SB3 has none), one learning rate for actor and critic and,
unless --sb3-preact, the actor's pre-activation penalty (agent.preact_l2; with the flag, PreactPenalty
adds its gradient to SB3's actor loss, on SB3's pre-tanh outputs).

Evaluation: the same FixedEvalSet (mmtorchrl.agents.selection: starts and targets drawn once from
train.eval.seed at up to the curriculum's final distance, its Brownian noise reseeded every time),
the deterministic policy, success = arrival within max_steps. Each learner is evaluated every
--eval-every frames; evaluation time is not counted in its wall-clock.

Alternation: the two learners run in two processes (so each has its own global torch, numpy and
Python random generators: SB3 draws from the global ones, and in one process the two learners'
draws would interleave) that hand a baton to each other at every evaluation point, so they take
turns on the machine in chunks of --eval-every frames and see the same load (this machine is
shared). Each learner's clock runs only while it holds the baton.
A learner stops at 95% evaluation success, at --max-frames or after --max-minutes of its own time.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import sys
import tempfile
import time
import traceback

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from mmtorchrl.agents.runlog import first_reaching, reaches  # noqa: E402
from mmtorchrl.cli.common import checked, one_line_main  # noqa: E402
from mmtorchrl.errors import ConfigError  # noqa: E402
from mmtorchrl.physics.motors import ACTION_HIGH, ACTION_LOW
from mmtorchrl.physics.obstacles import set_num_threads  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
TASKS = {  # --task: what both learners train on
    # full-control, free space, navigation, noise on: MLP on the local-frame target
    "free": ["motor=full_control", "world=free_space", "task=navigation", "env.brownian=true"],
    # the shipped square-channel recipe (cnn_small encoder on the sensor crop, 200-step episodes, its
    # curriculum and preact_l2) with DDPG instead of its TD3, like the free-space comparison
    "square": ["experiment=square_full_control", "agent=ddpg", "env.brownian=true"],
}
LEVELS = (0.90, 0.95)


# ==== taking turns ================================================================================

class Baton:
    """Two (or more) learners, each in its own process, take turns; a finished learner drops out.
    The turn and the set of live learners sit in shared memory under one multiprocessing
    Condition (pickled into the worker processes)."""

    def __init__(self, order, ctx=None):
        ctx = ctx or multiprocessing.get_context("spawn")
        self.order = list(order)
        self.cond = ctx.Condition()
        self._turn = ctx.Value("i", 0, lock=False)  # index into order; -1 = nobody left
        self._alive = ctx.Array("b", [1] * len(self.order), lock=False)

    @property
    def turn(self):
        return None if self._turn.value < 0 else self.order[self._turn.value]

    @property
    def alive(self):
        return [n for n, a in zip(self.order, self._alive) if a]

    def wait(self, name):
        with self.cond:
            self.cond.wait_for(lambda: self.turn == name)

    def _next(self, name) -> int:
        i = self.order.index(name)
        for k in range(1, len(self.order) + 1):
            j = (i + k) % len(self.order)
            if self._alive[j]:
                return j
        return -1

    def pass_on(self, name):
        with self.cond:
            self._turn.value = self._next(name)
            self.cond.notify_all()

    def finish(self, name):
        with self.cond:
            self._alive[self.order.index(name)] = 0
            if self.turn == name:
                self._turn.value = self._next(name)
            self.cond.notify_all()


class StopLearner(Exception):
    """Raised at an evaluation point to end a learner (target reached or budget spent)."""


def summarize(evals: list, elapsed: float = 0.0) -> dict:
    """Frames and own wall-clock to each success level, best success, frames and wall-clock run."""
    out = {"evals": evals}
    for lvl in LEVELS:
        hit = first_reaching(evals, lvl)
        out[f"frames_to_{int(lvl * 100)}"] = hit["frames"] if hit else None
        out[f"wall_s_to_{int(lvl * 100)}"] = hit["wall_s"] if hit else None
    out["best_success"] = max((e["success_rate"] for e in evals), default=float("nan"))
    out["frames"] = evals[-1]["frames"] if evals else 0
    out["wall_s"] = evals[-1]["wall_s"] if evals else elapsed
    return out


class Side:
    """One learner's clock (running only while it holds the baton) and evaluation record."""

    def __init__(self, name, baton: Baton, eval_set, max_frames: int, max_seconds: float, log=print):
        self.name, self.baton, self.eval_set = name, baton, eval_set
        self.max_frames, self.max_seconds = max_frames, max_seconds
        self.elapsed = 0.0
        self.evals = []  # dicts: frames, wall_s, success_rate, ...
        self.error = None
        self.updates = lambda: 0
        self.update_seconds = lambda: 0.0
        self.log = log
        self._t0 = None

    def resume(self):
        self.baton.wait(self.name)
        self._t0 = time.perf_counter()

    def pause(self):
        self.elapsed += time.perf_counter() - self._t0
        self._t0 = None

    def evaluation_point(self, frames: int, policy) -> dict:
        """Pause the clock, evaluate, record; stop (StopLearner) or hand over the baton and wait."""
        self.pause()
        res = self.eval_set.run(policy)
        rec = dict(frames=int(frames), wall_s=self.elapsed, **res)
        self.evals.append(rec)
        self.log(f"[{self.name:9s}] frames {frames:8d}  wall {self.elapsed:7.1f} s  "
                 f"eval success {res['success_rate']:.2f}  arrival {res['mean_arrival_time']:.2f} tau")
        if reaches(res["success_rate"], LEVELS[-1]) or frames >= self.max_frames or self.elapsed >= self.max_seconds:
            raise StopLearner
        self.baton.pass_on(self.name)
        self.resume()
        return res

    def summary(self) -> dict:
        return {**summarize(self.evals, self.elapsed), "error": self.error}

    def run(self, body):
        """Wait for the first turn, run the learner, always drop out at the end."""
        try:
            self.resume()
            body()
            if self._t0 is not None:
                self.pause()
        except StopLearner:
            pass
        except Exception as e:  # reported in the table, never hidden
            self.error = f"{type(e).__name__}: {e}"
            traceback.print_exc()
        finally:
            self.baton.finish(self.name)


# ==== configuration ===============================================================================

def compose_config(args):
    from hydra import compose, initialize_config_dir

    task = getattr(args, "task", "free")
    if task not in TASKS:
        raise SystemExit(f"--task: unknown task {task!r}; allowed: {', '.join(TASKS)}")
    from mmtorchrl.cli.overrides import check_overrides

    overrides = TASKS[task] + list(args.overrides)
    check_overrides(os.path.join(ROOT, "conf"), "config", overrides)  # one line naming the key, as train.py
    with initialize_config_dir(config_dir=os.path.join(ROOT, "conf"), version_base=None):
        cfg = compose("config", overrides=overrides)
    cfg.collector.total_frames = int(args.max_frames)
    cfg.train.eval.every_frames = int(args.eval_every)
    if args.eval_episodes:
        cfg.train.eval.num_episodes = int(args.eval_episodes)
    cfg.train.threads = int(args.threads)
    # each side's one (online) actor on the same evaluation set, and no other evaluation inside the timed run
    cfg.train.eval.target_actor = False
    cfg.train.eval.transport_runs = 0
    cfg.train.logger.backend = "none"
    cfg.train.logger.progress = False
    cfg.train.checkpoint.every_frames = 0
    cfg.train.checkpoint.save_replay = False
    cfg.env.device = "cpu"
    fpb, n = int(cfg.collector.frames_per_batch), int(cfg.env.num_envs)
    if args.eval_every % fpb or fpb % n:
        raise SystemExit(f"--eval-every ({args.eval_every}) must be a multiple of collector.frames_per_batch ({fpb}), "
                         f"itself a multiple of env.num_envs ({n})")
    return cfg


def make_eval_set(cfg):
    """The fixed evaluation set, built exactly as the trainer builds its own."""
    from mmtorchrl.agents.selection import FixedEvalSet
    from mmtorchrl.envs.factory import make_env

    probe = make_env(cfg, num_envs=1)
    e, c = cfg.train.eval, cfg.train.curriculum
    dist = float(e.max_distance) if e.max_distance else probe.world_size * float(c.T_e)
    return FixedEvalSet(lambda **kw: make_env(cfg, **kw), int(e.num_episodes), dist, seed=int(e.seed))


def _timed(fn):
    """(wrapper of fn that accumulates its run time, getter of the total seconds)."""
    total = [0.0]

    def wrapper(*a, **kw):
        t0 = time.perf_counter()
        try:
            return fn(*a, **kw)
        finally:
            total[0] += time.perf_counter() - t0

    return wrapper, lambda: total[0]


# ==== mmtorchrl ===================================================================================

class _EvalHook:
    """Stands in for the trainer's eval set: every evaluation is an evaluation point of the Side."""

    def __init__(self, side: Side, trainer):
        self.side, self.trainer = side, trainer

    def run(self, policy):
        return self.side.evaluation_point(self.trainer.frames, policy)


def mmtorchrl_learner(cfg, side: Side, run_dir: str):
    from mmtorchrl.agents.trainer import Trainer

    trainer = Trainer(cfg, run_dir=run_dir)
    trainer.selection.eval_set = _EvalHook(side, trainer)
    side.updates = lambda: trainer.updates
    trainer.update, side.update_seconds = _timed(trainer.update)
    return trainer.run


# ==== Stable-Baselines3 ===========================================================================

class _PreactPenaltyGrad(torch.autograd.Function):
    @staticmethod
    def forward(ctx, pre, coef):
        ctx.save_for_backward(pre)
        ctx.coef = coef
        return pre.view_as(pre)

    @staticmethod
    def backward(ctx, grad):
        (pre,) = ctx.saved_tensors
        return grad + (2.0 * ctx.coef / pre.numel()) * pre, None


class PreactPenalty(torch.nn.Module):
    """Identity whose backward adds the gradient of coef * mean(pre ** 2): put before SB3's final
    Tanh, it gives SB3's actor loss mmtorchrl's `agent.preact_l2` term without touching SB3's train()
    (only the actor loss back-propagates through the online actor; collection and targets run
    without grad)."""

    def __init__(self, coef: float):
        super().__init__()
        self.coef = coef

    def forward(self, pre):
        return _PreactPenaltyGrad.apply(pre, self.coef) if torch.is_grad_enabled() else pre


def sb3_learner(cfg, side: Side, seed: int, sb3_preact: bool = False):
    import gymnasium
    from stable_baselines3 import DDPG
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.common.vec_env import DummyVecEnv
    from stable_baselines3.her import HerReplayBuffer

    from mmtorchrl.agents.factories import make_curriculum
    from mmtorchrl.agents.networks import SmallConvEncoder
    from mmtorchrl.envs.gym import goal_conditioned_target, goal_observation, make_gym_env

    a, col, rp = cfg.agent, cfg.collector, cfg.replay
    n_envs = int(cfg.env.num_envs)
    motor = cfg.motor.name
    channel = cfg.world.name != "free_space"
    encoder = {"auto": "cnn_small" if channel else "mlp"}.get(a.encoder, a.encoder)
    if encoder != ("cnn_small" if channel else "mlp") or cfg.task.name == "timed_arrival":
        raise SystemExit("vs_sb3: compares navigation with the MLP encoder in free space and the cnn_small "
                         f"encoder in channels; got agent.encoder={a.encoder}, task={cfg.task.name}")
    W = int(cfg.env.sensor_size)

    class LocalTarget(BaseFeaturesExtractor):
        """(heading, achieved goal, desired goal) -> local-frame target / target_range: mmtorchrl's input.
        In a channel also the sensor crop (the observation's last W*W values) through mmtorchrl's own
        cnn_small encoder (a fresh copy per network, as mmtorchrl's actor and critic have theirs)."""

        def __init__(self, observation_space: gymnasium.spaces.Dict, target_range: float = 30.0):
            conv = SmallConvEncoder(W) if channel else None
            super().__init__(observation_space, features_dim=2 + (conv.out_features if channel else 0))
            self.target_range, self.conv = target_range, conv

        def forward(self, obs):
            target = goal_conditioned_target(obs["observation"], obs["achieved_goal"], obs["desired_goal"],
                                             self.target_range)
            if self.conv is None:
                return target
            sensor = obs["observation"][..., -W * W:].reshape(-1, 1, W, W)
            return torch.cat([target, self.conv(sensor)], -1)

    lo, hi = np.array(ACTION_LOW[motor]), np.array(ACTION_HIGH[motor])

    class AnnealedOU(ActionNoise):
        """The trainer's OU process (same sigma, theta, dt; scale annealed linearly from eps_init to
        eps_end over anneal_frames), expressed in SB3's [-1, 1]-scaled action units."""

        def __init__(self):
            super().__init__()
            n = a.noise
            self.sigma = float(n.sigma) * 2.0 / (hi - lo)  # raw units -> scaled units
            self.theta, self.dt = float(n.theta), float(n.dt)
            self.eps0, self.eps1 = float(n.eps_init), float(n.eps_end)
            frames = int(n.anneal_frames) if n.anneal_frames else int(col.total_frames)
            self.calls_to_end = max(frames // n_envs, 1)  # one call per motor per step
            self.calls = 0
            self.x = np.zeros_like(self.sigma)

        def __call__(self):
            self.x = self.x - self.theta * self.x * self.dt + self.sigma * math.sqrt(self.dt) * np.random.normal(
                size=self.x.shape)
            eps = max(self.eps1, self.eps0 - (self.eps0 - self.eps1) * self.calls / self.calls_to_end)
            self.calls += 1
            return (eps * self.x).astype(np.float32)

        def reset(self):
            self.x = np.zeros_like(self.sigma)

    copies = float(rp.her_ratio) / (1.0 - float(rp.her_ratio))
    if float(a.lr_actor) != float(a.lr_critic):
        print("vs_sb3: SB3 has one learning rate; using agent.lr_actor for both networks")
    venv = DummyVecEnv([lambda i=i: make_gym_env(cfg, seed=seed + 1 + i) for i in range(n_envs)])
    venv.seed(seed)
    model = DDPG(
        "MultiInputPolicy", venv,
        learning_rate=float(a.lr_actor), batch_size=int(a.batch_size), tau=float(a.tau), gamma=float(a.gamma),
        buffer_size=max(int(int(rp.capacity) / (1.0 + copies)), 1000),  # real transitions, as the trainer's capacity
        learning_starts=int(int(col.warmup_transitions) / (1.0 + copies)),
        train_freq=(int(col.frames_per_batch) // n_envs, "step"), gradient_steps=int(col.updates_per_batch),
        action_noise=VectorizedActionNoise(AnnealedOU(), n_envs),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=int(round(copies)), goal_selection_strategy=str(rp.her_strategy)),
        policy_kwargs=dict(net_arch=[int(h) for h in a.mlp_hidden], features_extractor_class=LocalTarget,
                           features_extractor_kwargs=dict(target_range=30.0)),
        seed=seed, device="cpu", verbose=0,
    )
    if sb3_preact and float(a.preact_l2):
        for net in (model.actor, model.actor_target):  # create_mlp(..., squash_output=True) ends in Tanh
            net.mu = torch.nn.Sequential(*net.mu[:-1], PreactPenalty(float(a.preact_l2)), net.mu[-1])
    motor_envs = [e.motor_env for e in venv.envs]
    curriculum = make_curriculum(cfg, motor_envs[0])
    for e in motor_envs:
        curriculum.advance(0, e)
    low_t, high_t = torch.as_tensor(lo, dtype=torch.float32), torch.as_tensor(hi, dtype=torch.float32)

    @torch.no_grad()
    def policy(td):
        """SB3's deterministic actor as a MotorEnv policy (for the shared FixedEvalSet)."""
        env = side.eval_set.env
        obs = goal_observation(env, td.get("pose"), td.get("desired_goal"), td.get("time"))
        model.policy.set_training_mode(False)
        scaled = model.policy.actor(obs)
        td.set("action", low_t + (scaled + 1.0) * 0.5 * (high_t - low_t))
        return td

    every = int(cfg.train.eval.every_frames)

    class Hook(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_eval = every

        def _on_step(self) -> bool:
            finished = int(np.sum(self.locals["dones"]))
            if finished:
                d = curriculum.advance(finished)
                for e in motor_envs:
                    e.max_target_distance = d
            if self.num_timesteps >= self.next_eval:
                self.next_eval += every
                try:
                    side.evaluation_point(self.num_timesteps, policy)
                except StopLearner:
                    return False
            return True

    side.updates = lambda: int(model._n_updates)
    model.train, side.update_seconds = _timed(model.train)  # SB3's gradient steps
    return lambda: model.learn(total_timesteps=int(col.total_frames), callback=Hook())


# ==== report ======================================================================================

def _fmt(v, unit=""):
    if v is None:
        return "not reached"
    return f"{v:.1f}{unit}" if isinstance(v, float) else f"{v}{unit}"


def _ratio(a, b):
    return f"{b / a:.2f}x" if a and b else "-"


def report(results: dict, log=print):
    m, s = results["mmtorchrl"], results["sb3"]
    rows = []
    for lvl in LEVELS:
        p = int(lvl * 100)
        rows.append((f"wall-clock to {p}% (s)", m[f"wall_s_to_{p}"], s[f"wall_s_to_{p}"]))
        rows.append((f"frames to {p}%", m[f"frames_to_{p}"], s[f"frames_to_{p}"]))
    rows.append(("best eval success", m["best_success"], s["best_success"]))
    rows.append(("frames run", m["frames"], s["frames"]))
    rows.append(("wall-clock run (s)", m["wall_s"], s["wall_s"]))
    fps = [r["frames"] / r["wall_s"] if r["wall_s"] else None for r in (m, s)]
    rows.append(("frames per s (incl. updates)", *fps))
    rows.append(("gradient updates", m["updates"], s["updates"]))
    rows.append(("  time in updates (s)", m["update_s"], s["update_s"]))
    ms = [1e3 * r["update_s"] / r["updates"] if r["updates"] else None for r in (m, s)]
    rows.append(("  ms per update", *ms))
    rows.append(("  everything else (s)", m["wall_s"] - m["update_s"], s["wall_s"] - s["update_s"]))
    log("")
    log(f"{'':32s} {'mmtorchrl':>14s} {'SB3':>14s} {'SB3 / mmtorchrl':>16s}")
    for name, x, y in rows:
        fx = _fmt(x) if not isinstance(x, float) else f"{x:.2f}"
        fy = _fmt(y) if not isinstance(y, float) else f"{y:.2f}"
        ratio = _ratio(x, y) if "success" not in name else "-"
        log(f"{name:32s} {fx:>14s} {fy:>14s} {ratio:>16s}")
    for k, r in results.items():
        if r.get("error"):
            log(f"{k} FAILED: {r['error']}")


def _learner_process(name: str, cfg, args, baton: Baton, queue):
    """Worker process: build one learner, run it in turns, report its summary on the queue."""
    # torch's and numba's pools, before building: SB3's gym envs run mmtorchrl's numba channel kernels too
    set_num_threads(args.threads)
    log = lambda msg: print(msg, flush=True)  # noqa: E731
    side = Side(name, baton, make_eval_set(cfg), args.max_frames, args.max_minutes * 60, log)
    res = None
    try:
        with tempfile.TemporaryDirectory() as run_dir:
            body = (mmtorchrl_learner(cfg, side, run_dir) if name == "mmtorchrl"
                    else sb3_learner(cfg, side, args.seed, args.sb3_preact))
            side.run(body)
        res = {**side.summary(), "updates": side.updates(), "update_s": side.update_seconds()}
    except Exception as e:  # failed before its first turn: report it, let the other learner go on
        traceback.print_exc()
        baton.finish(name)
        res = {**side.summary(), "updates": 0, "update_s": 0.0, "error": f"{type(e).__name__}: {e}"}
    finally:
        queue.put((name, res))


def run_pair(cfg, args) -> dict:
    """One mmtorchrl-vs-SB3 run at args.seed: the two learners in two processes, taking turns."""
    cfg = cfg.copy()
    cfg.env.seed = args.seed
    order = [args.first, "sb3" if args.first == "mmtorchrl" else "mmtorchrl"]
    ctx = multiprocessing.get_context("spawn")
    baton = Baton(order, ctx)
    queue = ctx.Queue()
    # spawned workers get this sys.path and import this file by its module name
    here = os.path.dirname(os.path.abspath(__file__))
    if here not in sys.path:
        sys.path.insert(0, here)
    procs = [ctx.Process(target=_learner_process, args=(k, cfg, args, baton, queue), name=k) for k in order]
    for p in procs:
        p.start()
    results = {}
    while len(results) < len(procs):
        try:
            name, res = queue.get(timeout=30)
            results[name] = res
        except Exception:  # queue.Empty: a worker that died without reporting (killed, segfault)
            for p, k in zip(procs, order):
                if not p.is_alive() and k not in results:
                    results[k] = {**summarize([]), "updates": 0, "update_s": 0.0,
                                  "error": f"worker exited with code {p.exitcode} without a result"}
                    baton.finish(k)
    for p in procs:
        p.join()
    return results


def seeds_report(per_seed: dict, log=print):
    """One row per seed (wall-clock and frames to 95%, ratio) and the median ratio over seeds; a
    learner that never reached 95% counts as its whole run (a lower bound on its time)."""
    log("")
    log(f"{'seed':>4s} {'mmtorchrl s':>12s} {'frames':>8s} {'SB3 s':>9s} {'frames':>8s} {'SB3 / mmtorchrl':>16s}")
    ratios = []
    for seed, r in per_seed.items():
        m, s = r["mmtorchrl"], r["sb3"]
        tm, ts = m["wall_s_to_95"], s["wall_s_to_95"]
        fm, fs = m["frames_to_95"], s["frames_to_95"]
        lo = "" if ts is not None else ">"  # SB3 never got there: at least its whole run
        ratio = ((ts if ts is not None else s["wall_s"]) / tm) if tm else None
        if ratio is not None:
            ratios.append(ratio)
        fmt = lambda v: "never" if v is None else f"{v:.1f}"  # noqa: E731
        log(f"{seed:>4} {fmt(tm):>12s} {str(fm or 'never'):>8s} {fmt(ts):>9s} {str(fs or 'never'):>8s} "
            f"{(lo + f'{ratio:.2f}x') if ratio is not None else '-':>16s}")
    if ratios:
        log(f"median SB3 / mmtorchrl wall-clock to 95% over {len(ratios)} seeds: {float(np.median(ratios)):.2f}x "
            f"(min {min(ratios):.2f}x, max {max(ratios):.2f}x)")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--max-frames", type=checked("int>=1"), default=300_000, help="frame budget per learner")
    ap.add_argument("--max-minutes", type=checked(">0"), default=20.0, help="wall-clock budget per learner (own clock)")
    ap.add_argument("--eval-every", type=checked("int>=1"), default=12_800, help="frames between evaluations (turn length)")
    ap.add_argument("--eval-episodes", type=checked("int>=0"), default=0, help="size of the fixed evaluation set (0 = config)")
    ap.add_argument("--threads", type=checked("int>=1"), default=2, help="torch threads (both learners)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, nargs="+", default=None,
                    help="run once per seed (one after the other) and print the median ratio; overrides --seed")
    ap.add_argument("--task", choices=sorted(TASKS), default="free",
                    help="free: full-control in free space (MLP); square: the square-channel recipe with DDPG (cnn_small)")
    ap.add_argument("--first", choices=["mmtorchrl", "sb3"], default="mmtorchrl", help="who takes the first turn")
    ap.add_argument("--sb3-preact", action="store_true",
                    help="give SB3's actor loss mmtorchrl's agent.preact_l2 penalty (PreactPenalty before its Tanh)")
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides for both learners (after --)")
    ap.add_argument("--from-json", default=None,
                    help="print the per-seed table of a saved --json (levels recomputed from its evaluations) and exit")
    args = ap.parse_args(argv)
    if args.from_json:
        try:
            with open(args.from_json) as f:
                saved = json.load(f)
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise ConfigError(f"--from-json: cannot read {args.from_json!r} as JSON ({type(e).__name__})") from None
        if not isinstance(saved, dict) or not (("per_seed" in saved) or ("mmtorchrl" in saved and "sb3" in saved)):
            raise ConfigError(f"--from-json: {args.from_json!r} is not a file written by --json")
        per_seed = saved.get("per_seed", {args.seed: saved})
        per_seed = {k: {n: summarize(r[n]["evals"]) for n in ("mmtorchrl", "sb3")} for k, r in per_seed.items()}
        seeds_report(per_seed)
        return per_seed
    torch.set_num_threads(args.threads)
    args.seeds = args.seeds or [args.seed]
    cfg = compose_config(args)
    log = lambda msg: print(msg, flush=True)  # noqa: E731
    print(f"task: {cfg.motor.name} {cfg.world.name} {cfg.task.name}, lam={cfg.env.lam}, num_envs={cfg.env.num_envs}, "
          f"batch={cfg.agent.batch_size}, lr={cfg.agent.lr_actor}, gamma={cfg.agent.gamma}, tau={cfg.agent.tau}, "
          f"encoder={cfg.agent.encoder}, max_steps={cfg.env.max_steps}, preact_l2={cfg.agent.preact_l2}, "
          f"hidden={list(cfg.agent.mlp_hidden)}, updates/batch={cfg.collector.updates_per_batch}/"
          f"{cfg.collector.frames_per_batch} frames, her_ratio={cfg.replay.her_ratio}, threads={args.threads}",
          flush=True)
    results = {}
    for seed in args.seeds:
        print(f"== seed {seed} ==", flush=True)
        args.seed = seed
        results[seed] = run_pair(cfg, args)
        report(results[seed], log)
    if len(args.seeds) > 1:
        seeds_report(results, log)
    out = results[args.seeds[0]] if len(args.seeds) == 1 else {"per_seed": results}
    out["config"] = dict(args=vars(args), machine=f"{os.cpu_count()} CPUs, torch {torch.__version__}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1, default=str)
    return out


if __name__ == "__main__":
    one_line_main(main)
