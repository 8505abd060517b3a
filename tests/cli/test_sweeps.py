"""Distributed sweeps: the launcher configs in conf/hydra/launcher compose, and a tiny
motor x R x lambda multirun runs end to end through hydra-joblib-launcher."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[2]
CONF = str(ROOT / "conf")

# the smallest training that still collects, relabels, updates, evaluates and checkpoints
TINY = ["env.num_envs=8", "env.max_steps=16", "collector.total_frames=256", "collector.frames_per_batch=128",
        "collector.updates_per_batch=2", "collector.warmup_transitions=32", "agent.batch_size=16",
        "agent.mlp_hidden=[16,16]", "replay.capacity=1000", "train.eval.every_frames=256",
        "train.eval.num_episodes=4", "train.logger.backend=none", "train.logger.progress=false",
        "train.checkpoint.every_frames=0", "train.threads=1"]


def _launcher(name, *overrides):
    with initialize_config_dir(config_dir=CONF, version_base=None):
        cfg = compose("config", overrides=[f"hydra/launcher={name}", *overrides], return_hydra_config=True)
    return cfg.hydra.launcher


def test_local_launcher_extends_joblib():
    la = _launcher("local")
    assert la._target_ == "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"
    assert la.n_jobs == 2 and la.prefer == "processes"
    assert "pre_dispatch" in la  # fields the plugin's schema adds
    assert _launcher("local", "hydra.launcher.n_jobs=8").n_jobs == 8


def test_slurm_launcher_fields():
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    la = _launcher("slurm", "hydra.launcher.partition=gpu", "hydra.launcher.timeout_min=30")
    assert la._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert la.partition == "gpu" and la.timeout_min == 30 and la.cpus_per_task == 4
    assert la.gpus_per_node == 0 and la.array_parallelism == 64 and la.setup is None


@pytest.mark.slow
@pytest.mark.skipif(not (ROOT / "train.py").exists(), reason="train.py not in this checkout")
def test_joblib_multirun_motor_R_lambda(tmp_path):
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, str(ROOT / "train.py"), "-m", "hydra/launcher=local", "motor=full_control", "motor.R=1,3",
           "env.lam=0.194", f"hydra.sweep.dir={sweep}", *TINY]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    runs = sorted(p.name for p in sweep.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert runs == ["0_full_control_R1_lam0.194_free_space_navigation_seed0",
                    "1_full_control_R3_lam0.194_free_space_navigation_seed0"]
    for r in runs:
        assert (sweep / r / "checkpoints" / "last.pt").is_file()
        assert "motor.R=" in (sweep / r / ".hydra" / "overrides.yaml").read_text()
    assert (sweep / "multirun.yaml").is_file()
