"""Shared test helpers: the repository root, a tiny training budget and its config.

Imported as `from helpers import ROOT, TINY, cfg` (pyproject's pytest `pythonpath` holds tests/)."""
from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parent.parent
# a training run of seconds: 8 envs, 10-step episodes, 4 batches of 64 frames, 2 updates of batch 16 each
TINY = ["env.num_envs=8", "env.max_steps=10", "collector.frames_per_batch=64", "collector.total_frames=256",
        "collector.updates_per_batch=2", "collector.warmup_transitions=64", "agent.batch_size=16",
        "replay.capacity=4000", "train.eval.every_frames=128", "train.eval.num_episodes=4",
        "train.checkpoint.every_frames=128", "train.logger.progress=false", "agent.mlp_hidden=[32,32]",
        "train.eval.transport_runs=0"]


def cfg(*overrides):
    """conf/config.yaml composed with TINY and `overrides` (later ones win)."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        return compose("config", overrides=TINY + list(overrides))
