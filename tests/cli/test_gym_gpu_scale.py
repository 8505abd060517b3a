"""benchmarks/gpu_scale.py at toy size on the CPU (CI has no GPU; the same code runs with --device cuda)."""
import importlib.util
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("gpu_scale", ROOT / "benchmarks" / "gpu_scale.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_gpu_scale_runs_on_cpu(capsys):
    res = _module().main(["--device", "cpu", "--sizes", "64", "--seconds", "0.05", "--updates-batch", "16",
                          "--train-envs", "8", "--sections", "sim", "train"])
    sim = res["sim"]
    assert set(sim) == {(w, r, 64) for w in ("free_space", "square_channel") for r in (False, True)}
    assert all(v is not None and v > 0 for v in sim.values())
    assert set(res["train"]) == {("free_space", 16), ("square_channel", 16)}
    assert all(v > 0 for v in res["train"].values())
    out = capsys.readouterr().out
    assert "motor-steps/s" in out and "Trainer.update()" in out


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_gpu_scale_sync_audit_on_cuda():
    """Host round-trips (CUDA syncs): only at the call sites docs/BENCHMARKS.md lists (its table "Host round-trips
    in the hot loop"), and none of mmtorchrl's own in a free-space env.step."""
    found = _module().sync_section("cuda", 256)
    documented = {"mmtorchrl/physics/obstacles.py", "mmtorchrl/envs/motor_env.py", "mmtorchrl/envs/worlds.py",
                  "mmtorchrl/agents/trainer.py", "mmtorchrl/agents/hindsight.py"}
    ours = {(label, where) for (label, where) in found if where.startswith("mmtorchrl/")}
    assert all(where.rsplit(":", 1)[0] in documented for _, where in ours), sorted(ours)
    assert not [w for label, w in ours if label == "free_space env.step"], sorted(ours)
