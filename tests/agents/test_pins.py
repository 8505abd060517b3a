"""Behaviour pins: seeded results that a refactor must reproduce digit for digit.

- `pins/evaluate_tiny.json`: the results.json of each of the paper's protocols (`evaluate.py evaluate=tiny`)
  over every shipped policy and the classical baselines.
- `pins/checkpoints.json`: fingerprints of the weights after short seeded training runs, one of the
  paper's method alone and one of a recipe with imitation (planner demonstrations, labels, BC, BC
  pretraining).

Regenerate (only when a change of results is intended, and say so in the commit):
`MMTORCHRL_WRITE_PINS=1 python -m pytest tests/agents/test_pins.py -m slow`.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
PINS = ROOT / "tests" / "pins"
WRITE = os.environ.get("MMTORCHRL_WRITE_PINS") == "1"

BASELINES = ["baseline@full_control", "baseline@rotor_R1", "baseline@rotor_R3", "baseline@rotor_R5",
             "baseline@translator"]
TINY_TRAIN = ["env.num_envs=8", "env.max_steps=10", "collector.frames_per_batch=64", "collector.updates_per_batch=2",
              "collector.warmup_transitions=64", "agent.batch_size=16", "replay.capacity=4000",
              "train.eval.every_frames=128", "train.eval.num_episodes=4", "train.checkpoint.every_frames=0",
              "train.logger.progress=false", "train.logger.backend=none"]
RUNS = {
    "paper_method": TINY_TRAIN + ["collector.total_frames=512", "agent.mlp_hidden=[32,32]"],
    "imitation_square_rotor_R1": ["experiment=square_rotor_R1"] + TINY_TRAIN + [
        "collector.total_frames=384", "imitation.frames=128", "imitation.pretrain_updates=4",
        "imitation.bc_capacity=2000", "env.sensor_size=12", "env.max_steps=20"],
}


def _pinned_threads_env() -> dict:
    """The subprocess's environment without the OMP_NUM_THREADS that tests/conftest.py gives xdist workers:
    the pinned results were computed with torch's default thread count, and a convolution's float sums
    differ in their last bits with another count."""
    return {**{k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}, "RL_WARNINGS": "0"}


def _compare_or_write(name: str, got):
    f = PINS / name
    if WRITE:
        f.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    want = json.loads(f.read_text())
    assert got == want, f"{name}: results differ from the pinned ones"


def _fingerprint(state: dict) -> dict:
    """sha256 of each tensor's bytes (and its sum, to say how far a mismatch is)."""
    out = {}
    for k in sorted(state):
        t = state[k]
        if isinstance(t, torch.Tensor):
            t = t.detach().cpu().contiguous()
            out[k] = [hashlib.sha256(t.numpy().tobytes()).hexdigest()[:16], float(t.double().sum())]
    return out


@pytest.mark.slow
def test_seeded_training_runs_reproduce_their_pinned_weights(tmp_path):
    from hydra import compose, initialize_config_dir

    from mmtorchrl.agents.trainer import train

    got = {}
    for name, overrides in RUNS.items():
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
            cfg = compose("config", overrides=overrides)
        train(cfg, run_dir=tmp_path / name)
        ck = torch.load(tmp_path / name / "checkpoints" / "last.pt", weights_only=True)
        got[name] = {"frames": ck["frames"], "updates": ck["updates"], "actor": _fingerprint(ck["actor"]),
                     "loss": _fingerprint(ck["loss"])}
    _compare_or_write("checkpoints.json", got)


def _clean(x):
    """results.json without what names the machine or the run (paths, timings)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items() if k not in ("path", "out", "seconds", "time")}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


@pytest.mark.slow
def test_every_protocol_on_the_tiny_budget_reproduces_its_pinned_results(tmp_path):
    import mmtorchrl

    # the paper's line-up (free_, square_, cross_, timed_); the generalists (maps_) have their own tests
    policies = [n for n in mmtorchrl.list_pretrained() if not n.startswith("maps_")] + BASELINES
    out = tmp_path / "eval"
    pinned = "[policy_maps,steering,local,free_space,localization,channels,timed_arrival]"  # the paper's protocols
    p = subprocess.run([sys.executable, str(ROOT / "evaluate.py"), f"experiment={pinned}", "evaluate=tiny",
                        f"policies=[{','.join(policies)}]", "progress=false", "tensorboard=false",
                        f"hydra.run.dir={out}"], cwd=tmp_path, capture_output=True, text=True, timeout=1500,
                       env=_pinned_threads_env())
    assert p.returncode == 0, p.stderr[-3000:]
    got = {d.name: _clean(json.loads((d / "results.json").read_text())) for d in sorted(out.iterdir())
           if (d / "results.json").is_file()}
    assert len(got) == 7, sorted(got)
    _compare_or_write("evaluate_tiny.json", got)
