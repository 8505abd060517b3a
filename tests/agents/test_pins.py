"""Behaviour pins: seeded results that a refactor must reproduce (to float32 rounding, `REL`: other CPUs' vector
units and other thread counts sum in another order).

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
import math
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


REL, ABS = 1e-3, 1e-6  # float32 sums round differently on CPUs with other vector units (AVX2, AVX-512): up to ~2e-4


def _mismatch(got, want, path="") -> str | None:
    """Where `got` departs from `want`, or None: the same keys, lengths, strings and integers; floats equal to
    REL / ABS; a weight fingerprint [sha, sum] by its sum (its bytes' hash holds only on the recording CPU)."""
    if isinstance(want, dict):
        if not isinstance(got, dict) or set(got) != set(want):
            return f"{path}: keys {sorted(got) if isinstance(got, dict) else got} != {sorted(want)}"
        return next((m for k in sorted(want) if (m := _mismatch(got[k], want[k], f"{path}/{k}"))), None)
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return f"{path}: {got} != {want}"
        fingerprint = len(want) == 2 and isinstance(want[0], str) and isinstance(want[1], float)
        pairs = list(zip(got, want))[1:] if fingerprint else zip(got, want)
        return next((m for i, (g, w) in enumerate(pairs) if (m := _mismatch(g, w, f"{path}[{i}]"))), None)
    if isinstance(want, float) and isinstance(got, (int, float)) and not isinstance(got, bool):
        return None if math.isclose(got, want, rel_tol=REL, abs_tol=ABS) else f"{path}: {got} != {want}"
    return None if got == want else f"{path}: {got!r} != {want!r}"


def _compare_or_write(name: str, got):
    f = PINS / name
    if WRITE:
        f.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    want = json.loads(f.read_text())
    where = None if got == want else _mismatch(json.loads(json.dumps(got)), want)
    assert where is None, f"{name}: results differ from the pinned ones at {where}"


def test_the_pin_comparison_allows_float_rounding_only():
    want = {"a": [0.5, 2], "w": {"x": ["0123456789abcdef", 1.5]}, "s": "ok"}
    close = {"a": [0.5 * (1 + 1e-5), 2], "w": {"x": ["fedcba9876543210", 1.5 + 1e-7]}, "s": "ok"}
    assert _mismatch(close, want) is None
    for bad in ({"a": [0.51, 2], "w": {"x": ["0123456789abcdef", 1.5]}, "s": "ok"},
                {"a": [0.5, 3], "w": {"x": ["0123456789abcdef", 1.5]}, "s": "ok"},
                {"a": [0.5, 2], "w": {"x": ["0123456789abcdef", 1.6]}, "s": "ok"},
                {"a": [0.5, 2], "w": {"x": ["0123456789abcdef", 1.5]}, "s": "no"},
                {"a": [0.5, 2], "w": {}, "s": "ok"}):
        assert _mismatch(bad, want) is not None, bad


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
                        "threads=1",  # one thread: as fast beside other jobs as alone; its float sums match to REL
                        f"hydra.run.dir={out}"], cwd=tmp_path, capture_output=True, text=True, timeout=1500,
                       env={**os.environ, "RL_WARNINGS": "0"})
    assert p.returncode == 0, p.stderr[-3000:]
    got = {d.name: _clean(json.loads((d / "results.json").read_text())) for d in sorted(out.iterdir())
           if (d / "results.json").is_file()}
    assert len(got) == 7, sorted(got)
    _compare_or_write("evaluate_tiny.json", got)
