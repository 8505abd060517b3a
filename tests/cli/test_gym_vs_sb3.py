"""benchmarks/vs_sb3.py end to end at toy size: both learners train in turns on the same task and
are scored on the same fixed evaluation set."""
import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
ROOT = Path(__file__).resolve().parents[2]


def _module():
    """benchmarks/vs_sb3.py as module `vs_sb3` (registered, so its worker processes can unpickle it)."""
    if "vs_sb3" in sys.modules:
        return sys.modules["vs_sb3"]
    spec = importlib.util.spec_from_file_location("vs_sb3", ROOT / "benchmarks" / "vs_sb3.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["vs_sb3"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_vs_sb3_smoke(tmp_path, capsys):
    vs = _module()
    res = vs.main(["--max-frames", "1280", "--eval-every", "640", "--eval-episodes", "6", "--threads", "1",
                   "--json", str(tmp_path / "r.json"), "--", "env.num_envs=16", "collector.frames_per_batch=320",
                   "collector.updates_per_batch=2", "collector.warmup_transitions=400", "agent.mlp_hidden=[32,32]"])
    for name in ("mmtorchrl", "sb3"):
        r = res[name]
        assert r["error"] is None
        assert [e["frames"] for e in r["evals"]] == [640, 1280]
        assert all(0.0 <= e["success_rate"] <= 1.0 for e in r["evals"])
        assert r["updates"] > 0 and r["wall_s"] > 0
    out = capsys.readouterr().out
    assert "wall-clock to 90% (s)" in out and "frames to 95%" in out
    assert (tmp_path / "r.json").stat().st_size > 0


def test_both_learners_get_the_same_evaluation_set():
    import argparse

    import torch

    vs = _module()
    args = argparse.Namespace(overrides=[], max_frames=1280, eval_every=1280, eval_episodes=5, threads=1)
    cfg = vs.compose_config(args)
    a, b = vs.make_eval_set(cfg), vs.make_eval_set(cfg)
    assert a.pose.shape == (5, 3)
    assert torch.equal(a.pose, b.pose) and torch.equal(a.goal, b.goal)
    assert float((a.goal - a.pose[:, :2]).norm(dim=-1).max()) <= 100.0 + 1e-4


def test_baton_alternates_and_survives_a_finished_learner():
    vs = _module()
    baton = vs.Baton(["a", "b"])
    assert baton.turn == "a"
    baton.pass_on("a")
    assert baton.turn == "b"
    baton.finish("a")
    baton.pass_on("b")
    assert baton.turn == "b"  # alone now: keeps the turn
    baton.finish("b")
    assert baton.turn is None


def test_sb3_preact_penalty_adds_exactly_the_penalty_gradient():
    import torch

    vs = _module()
    x = torch.randn(8, 2, generator=torch.Generator().manual_seed(0), requires_grad=True)
    out = vs.PreactPenalty(0.3)(x)
    assert torch.equal(out, x)
    torch.tanh(out).sum().backward()
    ours, x.grad = x.grad.clone(), None
    (torch.tanh(x).sum() + 0.3 * x.pow(2).mean()).backward()
    assert torch.allclose(ours, x.grad)
    with torch.no_grad():
        assert torch.equal(vs.PreactPenalty(0.3)(x), x)


def test_seeds_report_median_ratio_counts_a_learner_that_never_arrived_as_its_whole_run():
    vs = _module()

    def side(t95, wall):
        return {"wall_s_to_95": t95, "frames_to_95": 100 if t95 else None, "wall_s": wall}

    per_seed = {0: {"mmtorchrl": side(2.0, 2.0), "sb3": side(6.0, 6.0)},
                1: {"mmtorchrl": side(4.0, 4.0), "sb3": side(None, 40.0)},   # SB3 never: >= 10x
                2: {"mmtorchrl": side(5.0, 5.0), "sb3": side(5.0, 5.0)}}
    lines = []
    vs.seeds_report(per_seed, lines.append)
    assert any(line.strip().endswith(">10.00x") for line in lines)
    assert lines[-1].startswith("median SB3 / mmtorchrl wall-clock to 95% over 3 seeds: 3.00x")


def test_95_of_100_counts_as_95_percent():
    """Success rates logged through float32 (TensorBoard) read 0.949999988 for 95/100: still 95%."""
    import numpy as np

    vs = _module()
    side = vs.Side("x", vs.Baton(["x"]), None, 10, 10.0)
    side.evals = [{"frames": 10, "wall_s": 1.0, "success_rate": float(np.float32(0.95))}]
    assert side.summary()["frames_to_95"] == 10
    from mmtorchrl.agents.runlog import first_reaching

    assert first_reaching([{"success_rate": float(np.float32(0.9))}], 0.9) is not None


def test_from_json_recomputes_levels_from_the_saved_evaluations(tmp_path, capsys):
    import json

    import numpy as np

    vs = _module()
    ev = lambda f, w, x: {"frames": f, "wall_s": w, "success_rate": x}  # noqa: E731
    saved = {"per_seed": {"0": {"mmtorchrl": {"evals": [ev(10, 1.0, 0.5), ev(20, 2.0, float(np.float32(0.95)))]},
                                "sb3": {"evals": [ev(10, 3.0, 0.5), ev(20, 6.0, 0.97)]}}}}
    (tmp_path / "r.json").write_text(json.dumps(saved))
    out = vs.main(["--from-json", str(tmp_path / "r.json")])
    assert out["0"]["mmtorchrl"]["frames_to_95"] == 20 and out["0"]["sb3"]["wall_s_to_95"] == 6.0
    assert "3.00x" in capsys.readouterr().out
