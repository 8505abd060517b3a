"""The benchmark scripts run (tiny sizes) and report positive throughputs; no timing is asserted."""
import importlib.util
import os

import pytest
import torch

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")


def _load(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, "benchmarks", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_sim_throughput_runs():
    rows = _load("sim_throughput").main(["--sizes", "4", "--seconds", "0.01"])
    assert len(rows) == 2 and all(min(r[2:]) > 0 for r in rows)


def test_sim_throughput_breakdown_covers_the_step():
    out = _load("sim_throughput").main(["--breakdown", "--sizes", "8", "--seconds", "0.01"])
    assert len(out) == 2  # free space, square channel
    for parts in out:
        assert list(parts) == ["noise draw", "physics without the noise draw", "sensor crop", "reward function",
                               "rest of MotorEnv._step", "EnvBase.step bookkeeping"]
        assert parts["noise draw"] > 0 and parts["sensor crop"] > 0 and parts["reward function"] > 0


def test_update_cost_runs_every_variant_and_restores_the_trainer():
    from mmtorchrl.agents.networks import Actor

    record = Actor.recording_pre_activation
    out = _load("update_cost").main(["--fill-frames", "640", "--updates", "2", "--repeats", "1", "--",
                                     "env.num_envs=16", "collector.frames_per_batch=320",
                                     "collector.updates_per_batch=2", "collector.warmup_transitions=400",
                                     "agent.mlp_hidden=[32,32]"])
    assert set(out) == {"current trainer", "torchrl SoftUpdate", "per-tensor Adam", "second actor pass",
                        "none of the savings", "fused Adam"}
    assert all(v > 0 for v in out.values())
    assert Actor.recording_pre_activation is record


@pytest.mark.slow
@pytest.mark.parametrize("script, args, line", [  # one per script: its `__main__` block, in a process of its own
    ("gpu_scale.py", ["--sizes", "0"], "gpu_scale.py: error: argument --sizes: must be an integer >= 1, got '0'"),
    ("explorer_cost.py", ["--maps", "2"], "error: world.family: mixed needs world.maps >= 4"),
    ("sim_throughput.py", ["--worlds", "moon"], "error: world: unknown world 'moon'; allowed:"),
    ("soak.py", ["--worlds", "free_space"], "error: --worlds: 'free_space' has no walls to soak; allowed:"),
    ("update_cost.py", ["--repeats", "0"], "update_cost.py: error: argument --repeats: must be an integer >= 1"),
    ("vs_sb3.py", ["--from-json", "/no/such.json"], "error: --from-json: cannot read '/no/such.json' as JSON"),
])
def test_benchmark_bad_input_is_one_error_line(script, args, line):
    """Bad flags end in one `error:` line and exit 2 (argparse's usage line may precede it), not a traceback."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", script), *args], capture_output=True,
                       text=True, timeout=180, env=dict(os.environ, OMP_NUM_THREADS="1"))
    _one_error_line(r.returncode, r.stderr, line)
    assert "Traceback" not in r.stderr


def _one_error_line(status, stderr, line):
    err = [x for x in stderr.splitlines() if x.strip() and not x.startswith("usage:") and not x.startswith(" ")]
    assert status == 2 and len(err) == 1 and err[0].startswith(line), stderr


@pytest.mark.slow  # gpu_scale's import probes CUDA (~3 s)
@pytest.mark.parametrize("script, args, line", [
    ("gpu_scale.py", ["--device", "foo"], "error: --device: unknown device 'foo'; allowed: cpu, cuda, cuda:N"),
    ("update_cost.py", ["--", "env.foo=1"], "error: env.foo: no such config key; keys of env: num_envs"),
    ("vs_sb3.py", ["--", "motor=rotr"], "error: motor: unknown option 'rotr'; allowed: full_control, rotor, translator"),
])
def test_benchmark_bad_config_is_one_error_line_from_main(script, args, line, capsys):
    """More of the scripts' checks, through `one_line_main(main)` as their `__main__` blocks run it
    (test_benchmark_bad_input_is_one_error_line runs each block itself): any other exception than the
    exit fails the test, as a traceback would fail the script."""
    from mmtorchrl.cli.common import one_line_main

    with pytest.raises(SystemExit) as info:
        one_line_main(_load(script[:-3]).main, args)
    _one_error_line(info.value.code, capsys.readouterr().err, line)


def test_sim_throughput_numpy_yardstick_is_the_reference_loop():
    """The numpy loop the speed targets are scaled by integrates the same physics as reference_step."""
    import numpy as np

    from mmtorchrl.physics import reference_step
    from mmtorchrl.physics.motors import make_motor_params

    mod = _load("sim_throughput")
    p = make_motor_params("full_control", R=2.0)
    g = torch.Generator().manual_seed(3)
    n = 16
    pose = torch.randn(n, 3, generator=g, dtype=torch.float64)
    w = (torch.rand(n, generator=g, dtype=torch.float64) * 2 - 1) * p.w_max
    v = torch.rand(n, generator=g, dtype=torch.float64) * p.v_max
    noise = torch.randn(n, p.n_substeps, 3, generator=g, dtype=torch.float64)
    ref = reference_step(pose, w, v, p, noise)
    x, y, th = mod.numpy_step(*(pose[:, i].numpy() for i in range(3)), w.numpy(), v.numpy(), p, noise=noise.numpy())
    wrapped = np.remainder(th + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(np.stack([x, y, wrapped], -1), ref.numpy(), atol=1e-9)


def test_sim_throughput_targets_block(capsys):
    mod = _load("sim_throughput")
    rows = [("free_space", 1024, 9e5, 1e6, 1e5), ("square_channel", 1024, 2e5, 2e5, 1e4), ("free_space", 64, 1.0, 1.0, 1.0)]
    out = mod.print_targets(rows, numpy_rate=8e4)
    assert out == {"free_space": (9e5, 1.5e6, 8e5), "square_channel": (2e5, 3e5, 1.6e5)}
    text = capsys.readouterr().out
    assert "free_space N = 1024: MotorEnv.step 900,000 = 11.2x numpy; stated 1,500,000 missed; scaled 10x numpy = 800,000 met" in text
    assert "square_channel N = 1024: MotorEnv.step 200,000 = 2.5x numpy; stated 300,000 missed; scaled 2x numpy = 160,000 met" in text


@pytest.mark.slow  # three short trainings
def test_memory_cost_times_feed_forward_and_recurrent_updates():
    out = _load("memory_cost").main([
        "--fill-frames", "640", "--updates", "1", "--repeats", "1", "--", "env.num_envs=16",
        "collector.frames_per_batch=320", "collector.warmup_transitions=256", "collector.updates_per_batch=1",
        "agent.batch_size=32", "world.maps=2", "world.height=30", "world.width=40", "agent.mlp_hidden=[32,32]"])
    assert list(out) == ["feed-forward", "gru, burn-in 16", "gru, burn-in 8"]
    assert all(ms > 0 and fps > 0 for ms, fps in out.values())


def test_explorer_cost_times_the_planner_and_the_explorer():
    out = _load("explorer_cost").main(["--maps", "4", "--steps", "1"])
    assert list(out) == ["planner", "explorer"] and all(s > 0 for s in out.values())
