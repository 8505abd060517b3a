"""The learning test: full-control in free space, Brownian noise on, OU noise on, prioritized HER on,
reaches >= 90% deterministic success on the fixed evaluation set within a frame budget."""
import pytest
from helpers import ROOT
from hydra import compose, initialize_config_dir

from mmtorchrl.agents.trainer import train

# CI-sized budget, bounded by frames (not by wall clock): 64 envs, 1280 frames and 40 updates of
# batch 256 per iteration (the defaults), 38400 frames in all (about 1150 updates); curriculum
# T_d = 1000 episodes (the default). Seeds 0, 1, 2 reach >= 98% by 25600 frames.
BUDGET = ["collector.total_frames=38400", "collector.frames_per_batch=1280", "collector.updates_per_batch=40",
          "env.num_envs=64", "train.eval.every_frames=0", "train.eval.num_episodes=100",
          "train.logger.backend=none", "train.logger.progress=false", "train.checkpoint.every_frames=0"]


@pytest.mark.slow
def test_full_control_free_space_learns_with_her(tmp_path):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose("config", overrides=BUDGET + ["replay.her_ratio=0.8"])
    assert cfg.env.brownian and cfg.world.name == "free_space" and cfg.motor.name == "full_control"
    s = train(cfg, run_dir=tmp_path)
    assert s["final_eval_success"] >= 0.9, s
    # arrivals on the fixed set (targets up to 100a) take about the straight-line time at v_max
    assert s["final_eval_arrival_time"] < 5.0


# Where hindsight relabelling matters: targets 60-90a away from the start and no curriculum, so a
# motor exploring with OU noise almost never arrives by chance and the sparse reward really is
# sparse (with the default curriculum and targets from 1a on, chance arrivals are frequent and HER
# is not better at this budget: docs/TRAINING.md). Same budget as above,
# evaluated every 6400 frames on targets up to 90a. Over seeds 0-5 (the multirun in
# docs/TRAINING.md) HER's mean evaluation success over the six evaluations
# is 0.48-0.68, without HER 0.04-0.34, the per-seed gap 0.20-0.64 (seed 0: 0.57 vs 0.31); HER's
# best evaluation 1.00 in five seeds and 0.89 in one, without HER 0.06-0.70 (seed 0: 1.00 vs 0.58). All of it with
# the recipes' pre-activation penalty 1e-3: at the default 0, HER's seed 0 reaches only 0.48 within this budget.
SPARSE = ["agent.preact_l2=0.001", "train.curriculum.enabled=false", "train.curriculum.T_e=0.9", "env.min_target_distance=60",
          "train.eval.max_distance=90", "train.eval.every_frames=6400"]


def _learning_curve(tmp_path, her_ratio):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        budget = [o for o in BUDGET if not o.startswith("train.eval.every_frames=")]
        cfg = compose("config", overrides=budget + SPARSE + [f"replay.her_ratio={her_ratio}"])
    s = train(cfg, run_dir=tmp_path / f"her{her_ratio}")
    curve = [h["eval/success_rate"] for h in s["history"] if "eval/success_rate" in h]
    assert len(curve) == 6, curve
    return s, curve


@pytest.mark.slow
def test_her_beats_no_her_when_chance_arrivals_are_rare(tmp_path):
    her, her_curve = _learning_curve(tmp_path, 0.8)
    plain, plain_curve = _learning_curve(tmp_path, 0.0)
    assert her["best_eval_success"] >= 0.9, her_curve
    auc_her, auc_plain = sum(her_curve) / 6, sum(plain_curve) / 6
    assert auc_her - auc_plain >= 0.15, (her_curve, plain_curve)
    assert plain["best_eval_success"] < her["best_eval_success"], (her_curve, plain_curve)
