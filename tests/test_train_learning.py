"""The learning test: full-control in free space, Brownian noise on, OU noise on, prioritized HER on,
reaches >= 90% deterministic success on the fixed evaluation set within a frame budget."""
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from mmtorchrl.agents.trainer import train

ROOT = Path(__file__).resolve().parent.parent

# CI-sized budget, bounded by frames (not by wall clock): 64 envs, 1280 frames and 40 updates of
# batch 256 per iteration (the defaults), 38400 frames in all (about 1150 updates); curriculum
# T_d = 1000 episodes (the default). Seeds 0, 1, 2 reached >= 98% by 25600 frames when this was set.
BUDGET = ["collector.total_frames=38400", "collector.frames_per_batch=1280", "collector.updates_per_batch=40",
          "env.num_envs=64", "train.eval.every_frames=0", "train.eval.num_episodes=100",
          "train.logger.tensorboard=false", "train.logger.progress=false", "train.checkpoint.every_frames=0"]


@pytest.mark.slow
def test_full_control_free_space_learns_with_her(tmp_path):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose("config", overrides=BUDGET + ["replay.her_ratio=0.8"])
    assert cfg.env.brownian and cfg.world.name == "free_space" and cfg.motor.name == "full_control"
    s = train(cfg, run_dir=tmp_path)
    assert s["final_eval_success"] >= 0.9, s
    # arrivals on the fixed set (targets up to 100a) take about the straight-line time at v_max
    assert s["final_eval_arrival_time"] < 5.0
