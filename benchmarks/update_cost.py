"""Cost of one `Trainer.update()` (what train.py does per gradient step) with and without each of its
per-update savings, each measured in the same run and printed as a ratio to the trainer as it is.

    python benchmarks/update_cost.py                  # free space, MLP 256-256, batch 256 (vs_sb3's task)
    python benchmarks/update_cost.py --task square    # square-channel recipe with DDPG, cnn_small

Variants (each swaps one piece of the trainer for the slower alternative):
  torchrl SoftUpdate     torchrl's per-parameter soft update loop instead of ForeachSoftUpdate
  per-tensor Adam        torch.optim.Adam(foreach=False) (torch's CPU default) instead of foreach=True
  second actor pass      the preact_l2 penalty on a separate actor forward instead of the loss's own
  none of the savings    all three alternatives at once: the trainer without any of the savings
  fused Adam             torch.optim.Adam(fused=True), not adopted (slower here, not bit-identical)
The replay buffer is filled by a short training run first; each figure is the best of --repeats
blocks of --updates updates.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(__file__))

import vs_sb3  # noqa: E402  (the comparison's task configs)
from torchrl.objectives import SoftUpdate  # noqa: E402

from mmtorchrl.agents.networks import Actor  # noqa: E402
from mmtorchrl.agents.trainer import Trainer  # noqa: E402
from mmtorchrl.cli.common import checked, one_line_main  # noqa: E402


def ms_per_update(trainer, updates: int, repeats: int) -> float:
    for _ in range(10):
        trainer.update()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(updates):
            trainer.update()
        best = min(best, (time.perf_counter() - t0) / updates)
    return 1e3 * best


def _adam(trainer, **kw):
    for name in ("opt_actor", "opt_critic"):
        old = getattr(trainer, name)
        new = torch.optim.Adam(old.param_groups[0]["params"], lr=old.param_groups[0]["lr"], **kw)
        new.load_state_dict(old.state_dict())
        setattr(trainer, name, new)


@contextlib.contextmanager
def _record_nothing(self):
    yield []


@contextlib.contextmanager
def _swapped(trainer, soft=False, adam=None, second_pass=False):
    saved = trainer.target_updater, trainer.opt_actor, trainer.opt_critic
    record = Actor.recording_pre_activation
    try:
        if soft:
            trainer.target_updater = SoftUpdate(trainer.loss, tau=float(trainer.cfg.agent.tau))
        if adam:
            _adam(trainer, **adam)
        if second_pass:  # record nothing: the trainer falls back to its own actor forward
            Actor.recording_pre_activation = _record_nothing
        yield trainer
    finally:
        Actor.recording_pre_activation = record
        trainer.target_updater, trainer.opt_actor, trainer.opt_critic = saved


VARIANTS = [
    ("current trainer", {}),
    ("torchrl SoftUpdate", {"soft": True}),
    ("per-tensor Adam", {"adam": {"foreach": False}}),
    ("second actor pass", {"second_pass": True}),
    ("none of the savings", {"soft": True, "adam": {"foreach": False}, "second_pass": True}),
    ("fused Adam", {"adam": {"fused": True}}),
]


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--task", choices=sorted(vs_sb3.TASKS), default="free")
    ap.add_argument("--threads", type=checked("int>=1"), default=1)
    ap.add_argument("--fill-frames", type=checked("int>=1"), default=12800, help="frames trained first to fill the buffer")
    ap.add_argument("--updates", type=checked("int>=1"), default=100, help="updates per timed block")
    ap.add_argument("--repeats", type=checked("int>=1"), default=3, help="timed blocks per variant (the best is kept)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides (after --)")
    a = ap.parse_args(argv)
    args = argparse.Namespace(task=a.task, max_frames=a.fill_frames, eval_every=a.fill_frames, eval_episodes=0,
                              threads=a.threads, overrides=a.overrides)
    cfg = vs_sb3.compose_config(args)
    cfg.train.eval.num_episodes = 0
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, run_dir=run_dir)
        trainer.run()
        print(f"task {a.task}: encoder {trainer.net.encoder}, batch {cfg.agent.batch_size}, preact_l2 "
              f"{cfg.agent.preact_l2}, {a.threads} thread(s), buffer {len(trainer.replay)} transitions; "
              f"best of {a.repeats} x {a.updates} updates")
        out = {}
        for name, kw in VARIANTS:
            with _swapped(trainer, **kw):
                out[name] = ms_per_update(trainer, a.updates, a.repeats)
    ref = out["current trainer"]
    print(f"{'variant':22s} {'ms/update':>10s} {'ratio to current':>17s}")
    for name, ms in out.items():
        print(f"{name:22s} {ms:10.2f} {ms / ref:17.2f}")
    return out


if __name__ == "__main__":
    one_line_main(main)
