"""Training throughput: DDPG updates/s (paper CNN and MLP encoder, batch 64 and 256) and collection
frames/s with the policy in the loop, each beside the eager default (fp32, NCHW layout) measured in
the same run, printed as ratios.

    .venv/bin/python benchmarks/train_throughput.py [--threads 2] [--seconds 3]

One "update" is what train.py does per gradient step: sample from the prioritized buffer,
DDPGLoss forward + backward, two Adam steps, the priority update and the soft target update.
"""
from __future__ import annotations

import argparse
import contextlib
import time

import torch
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, set_exploration_type

from mmtorchrl.agents.factories import (
    make_actor_critic,
    make_collector,
    make_exploration_policy,
    make_loss,
    make_optimizer,
    make_replay_buffer,
    make_train_env,
)
from mmtorchrl.agents.networks import NetConfig
from mmtorchrl.cli.common import checked, one_line_main
from mmtorchrl.envs import MotorEnv
from mmtorchrl.physics.obstacles import set_num_threads

CFG = OmegaConf.create({
    "agent": {"loss": "ddpg", "loss_function": "l2", "gamma": 0.99, "tau": 0.01, "lr_actor": 2.5e-4,
              "lr_critic": 2.5e-4, "batch_size": 64,
              "noise": {"sigma": 0.5, "theta": 0.15, "dt": 0.1, "eps_init": 1.0, "eps_end": 0.1, "anneal_frames": 1}},
    "replay": {"capacity": 20000, "prioritized": True, "alpha": 0.6, "beta": 0.4, "eps": 1e-6},
    "collector": {"frames_per_batch": 1024, "init_random_frames": 0, "total_frames": 10**9},
})


def _fake_transitions(n, W, adim):
    from tensordict import TensorDict

    obs = lambda: dict(target=torch.randn(n, 2) * 10,  # noqa: E731
                       sensor=(torch.rand(n, 1, W, W) < 0.2).to(torch.uint8))
    return TensorDict(**obs(), action=torch.rand(n, adim),
                      next=TensorDict(**obs(), reward=torch.zeros(n, 1), done=torch.zeros(n, 1, dtype=torch.bool),
                                      terminated=torch.zeros(n, 1, dtype=torch.bool), batch_size=[n]),
                      batch_size=[n])


def updates_per_s(encoder, batch, channels_last, bf16, seconds):
    net = NetConfig("full_control", encoder=encoder, channels_last=channels_last)
    actor, critic = make_actor_critic(net)
    cfg = OmegaConf.merge(CFG, {"agent": {"batch_size": batch}})
    loss, updater = make_loss(cfg, actor, critic, None)
    oa, oc = make_optimizer(cfg, loss)
    rb = make_replay_buffer(cfg)
    rb.extend(_fake_transitions(20000, 30, 2))
    ctx = (lambda: torch.autocast("cpu", dtype=torch.bfloat16)) if bf16 else contextlib.nullcontext

    def step():
        b = rb.sample()
        with ctx():
            out = loss(b)
        oa.zero_grad()
        oc.zero_grad()
        (out["loss_value"] + out["loss_actor"]).backward()
        oa.step()
        oc.step()
        rb.update_tensordict_priority(b)
        updater.step()

    for _ in range(3):
        step()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        step()
        n += 1
    return n / (time.perf_counter() - t0)


def collect_frames_per_s(encoder, channels_last, seconds, num_envs=64):
    world = "free_space" if encoder == "mlp" else "square_channel"
    env = MotorEnv("full_control", world=world, num_envs=num_envs, seed=0)
    tenv = make_train_env(env)
    net = NetConfig("full_control", encoder=encoder, channels_last=channels_last)
    actor, _ = make_actor_critic(net)
    policy, _ = make_exploration_policy(CFG, actor, tenv.action_spec)
    col = make_collector(CFG, tenv, policy, 10**9)
    frames, t0 = 0, None
    with set_exploration_type(ExplorationType.RANDOM):
        for i, b in enumerate(col):
            if i == 1:
                t0 = time.perf_counter()
            elif i > 1:
                frames += b.numel()
                if time.perf_counter() - t0 > seconds:
                    break
    col.shutdown()
    return frames / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--threads", type=checked("int>=1"), default=2, help="torch and numba threads")
    ap.add_argument("--seconds", type=checked(">0"), default=3.0, help="time slice per measurement")
    a = ap.parse_args()
    set_num_threads(a.threads)  # torch's and numba's (the channel env's kernels)
    bf16_ok = torch.backends.mkldnn.is_available()
    print(f"torch {torch.__version__}, {a.threads} threads, {a.seconds:g} s per measurement")
    print("\nupdates/s (DDPG step incl. PER sample + priority update + soft update)")
    print(f"{'encoder':10s} {'batch':>5s} {'eager fp32':>11s} {'chan_last':>10s} {'ratio':>6s} {'+bf16':>8s} {'ratio':>6s}"
          f" {'vs cnn eager':>12s}")
    cnn_eager = {}
    for enc in ("cnn", "cnn_small", "mlp_sensor", "mlp"):
        for bs in (64, 256):
            base = updates_per_s(enc, bs, False, False, a.seconds)
            cl = updates_per_s(enc, bs, True, False, a.seconds) if enc == "cnn" else base
            bf = updates_per_s(enc, bs, enc == "cnn", True, a.seconds) if bf16_ok else float("nan")
            cnn_eager.setdefault(bs, base)
            print(f"{enc:10s} {bs:5d} {base:11.1f} {cl:10.1f} {cl / base:6.2f} {bf:8.1f} {bf / base:6.2f}"
                  f" {base / cnn_eager[bs]:12.1f}")
    if a.threads > 1:
        print(f"\nthreads (mlp, batch 256, eager): {a.threads} threads vs 1")
        many = updates_per_s("mlp", 256, False, False, a.seconds)
        set_num_threads(1)
        one = updates_per_s("mlp", 256, False, False, a.seconds)
        set_num_threads(a.threads)
        print(f"{a.threads} threads {many:8.1f}   1 thread {one:8.1f}   ratio {one / many:5.2f}")
    print("\ncollection frames/s (64 envs, OU-noised actor in the loop; cnn in square_channel, mlp in free space)")
    base = collect_frames_per_s("cnn", False, a.seconds)
    cl = collect_frames_per_s("cnn", True, a.seconds)
    print(f"cnn  eager NCHW {base:9.0f}   channels_last {cl:9.0f}   ratio {cl / base:5.2f}")
    for enc in ("cnn_small", "mlp_sensor"):
        ms = collect_frames_per_s(enc, False, a.seconds)
        print(f"{enc:10s} {ms:9.0f}   (ratio to cnn eager {ms / base:5.2f}, square_channel)")
    mlp = collect_frames_per_s("mlp", False, a.seconds)
    print(f"mlp  {mlp:9.0f}   (ratio to cnn eager {mlp / base:5.2f}, free space)")


if __name__ == "__main__":
    one_line_main(main)
