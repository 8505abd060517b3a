"""Checkpoints never run code from a file, survive faults, and refuse what they cannot read in one line."""
from __future__ import annotations

import io
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import ROOT, TINY, cfg

import mmtorchrl
from mmtorchrl.agents.checkpoint import (
    FORMAT,
    PRETRAINED_DIR,
    load_checkpoint,
    load_replay_state,
    replay_state,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from mmtorchrl.agents.trainer import NonFiniteError, Trainer, train
from mmtorchrl.errors import ConfigError


class _RunsCode:
    """Unpickling it runs a command: it creates the file `marker`."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _crafted(path: Path, marker: Path, **extra) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": FORMAT, "meta": {}, "x": _RunsCode(marker), **extra}, path)
    return path


def _one_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


def test_a_crafted_checkpoint_is_refused_by_every_library_entry_point_and_its_code_never_runs(tmp_path, capsys):
    from mmtorchrl.cli.overrides import resume_argv
    from mmtorchrl.cli.runlog import main as runlog_main
    from mmtorchrl.cli.ship import main as ship_main
    from mmtorchrl.eval.protocols import resolve_policies

    marker = tmp_path / "pwned"
    evil = _crafted(tmp_path / "evil.pt", marker)
    run = tmp_path / "run"
    _crafted(run / "checkpoints" / "last.pt", marker)
    (run / "tb").mkdir()
    calls = {
        "load_checkpoint": lambda: load_checkpoint(evil),
        "load_policy": lambda: mmtorchrl.load_policy(evil),
        "load_policy(run dir)": lambda: mmtorchrl.load_policy(run),
        "evaluate's policies=[...]": lambda: resolve_policies([str(evil)]),
        "resume= (train.py's command line)": lambda: resume_argv([f"resume={run}"]),
        "resume= (Trainer)": lambda: Trainer(cfg(f"resume={evil}", "train.logger.backend=none"),
                                             run_dir=tmp_path / "new"),
    }
    for where, call in calls.items():
        with pytest.raises(ConfigError) as info:
            call()
        msg = str(info.value)
        assert "\n" not in msg and ("evil.pt" in msg or "last.pt" in msg), (where, msg)
        assert "refused" in msg and "posix.system" in msg, (where, msg)
        assert not marker.exists(), where
    assert ship_main([str(evil), "x", "--out", str(tmp_path / "x.pt")]) == 2
    assert "refused" in _one_line(capsys.readouterr().err) and not (tmp_path / "x.pt").exists()
    try:  # runlog reads TensorBoard events, never a checkpoint: this run logged none
        rc = runlog_main([str(run)])
    except SystemExit as e:
        rc = e.code
    assert rc == 2 and "no evaluations" in _one_line(capsys.readouterr().err)
    assert not marker.exists()


@pytest.mark.slow
def test_a_crafted_checkpoint_is_refused_by_train_py_and_evaluate_py(tmp_path):
    marker = tmp_path / "pwned"
    evil = _crafted(tmp_path / "run" / "checkpoints" / "last.pt", marker)
    env = dict(os.environ, RL_WARNINGS="0")
    for script, args in (("train.py", [f"resume={tmp_path / 'run'}"]),
                         ("evaluate.py", ["experiment=free_space", "evaluate=tiny", f"policies=[{evil}]",
                                          f"hydra.run.dir={tmp_path / 'eval'}"])):
        p = subprocess.run([sys.executable, str(ROOT / script), *args], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 2, (script, p.stdout[-2000:], p.stderr[-2000:])
        line = _one_line(p.stderr)
        assert line.startswith(("error: checkpoint:", "error: policies[0]: checkpoint:")), line
        assert "refused" in line and str(evil) in line, line
        assert not marker.exists(), script


def test_every_shipped_policy_and_a_fresh_runs_checkpoints_load_without_unpickling_objects(tmp_path):
    shipped = sorted(PRETRAINED_DIR.glob("*.pt"))
    assert len(shipped) == len(mmtorchrl.list_pretrained()) >= 16
    for f in shipped:
        torch.load(f, weights_only=True)  # torch's own restricted unpickler, nothing allow-listed
        mmtorchrl.load_policy(f.stem)
    train(cfg("train.logger.backend=none"), run_dir=tmp_path)
    for name in ("last.pt", "best.pt"):
        ck = torch.load(tmp_path / "checkpoints" / name, weights_only=True)
        assert ck["format"] == FORMAT and ck["frames"] > 0
        mmtorchrl.load_policy(tmp_path / "checkpoints" / name)
    assert "replay" in torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)


def test_replay_state_round_trips_priorities_and_samples_exactly(tmp_path):
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage, TensorDictPrioritizedReplayBuffer

    def buffer():
        return TensorDictPrioritizedReplayBuffer(alpha=0.6, beta=0.4, storage=LazyTensorStorage(64), batch_size=8,
                                                 priority_key="td_error")

    rb = buffer()
    rb.extend(TensorDict({"x": torch.arange(50.0), "td_error": torch.rand(50)}, [50]))
    batch = rb.sample()
    batch.set("td_error", torch.rand(8) * 5)
    rb.update_tensordict_priority(batch)
    f = tmp_path / "rb.pt"
    torch.save(replay_state(rb), f)
    other = buffer()
    load_replay_state(other, torch.load(f, weights_only=True))
    idx = torch.arange(64)
    for k in ("_sum_tree", "_min_tree"):
        assert torch.equal(getattr(other._sampler, k)[idx], getattr(rb._sampler, k)[idx])
    assert other._sampler._sum_tree.query(0, 64) == rb._sampler._sum_tree.query(0, 64)
    assert other._sampler._max_priority == rb._sampler._max_priority and len(other) == 50
    np.random.seed(3)  # the prioritized sampler draws its masses from numpy's global generator
    a = rb.sample()
    np.random.seed(3)
    b = other.sample()
    assert torch.equal(a["index"], b["index"]) and torch.equal(a["x"], b["x"])
    assert torch.equal(a["priority_weight"], b["priority_weight"])


def test_rng_state_round_trips_through_a_weights_only_file(tmp_path):
    from mmtorchrl.envs import MotorEnv

    env = MotorEnv(num_envs=2, seed=5)
    np.random.seed(11)
    random.seed(12)
    torch.manual_seed(13)
    f = tmp_path / "rng.pt"
    torch.save(rng_state(env), f)
    want = (np.random.rand(3), random.random(), torch.rand(3), torch.rand(3, generator=env.rng))
    np.random.seed(0), random.seed(0), torch.manual_seed(0), env.rng.manual_seed(0)
    set_rng_state(torch.load(f, weights_only=True), env)
    got = (np.random.rand(3), random.random(), torch.rand(3), torch.rand(3, generator=env.rng))
    assert np.array_equal(want[0], got[0]) and want[1] == got[1]
    assert torch.equal(want[2], got[2]) and torch.equal(want[3], got[3])


def _old_style_checkpoint(tmp_path) -> Path:
    """A training checkpoint as mmtorchrl wrote them with pickled numpy state and TorchRL segment trees."""
    run = tmp_path / "old"
    train(cfg("train.logger.backend=none", "train.eval.num_episodes=0"), run_dir=run)
    last = run / "checkpoints" / "last.pt"
    ck = torch.load(last, weights_only=True)
    n = ck["rng"]["numpy"]
    ck["rng"]["numpy"] = (n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["cached_gaussian"])
    tr = Trainer(cfg("train.logger.backend=none", "train.eval.num_episodes=0", f"resume={last}"),
                 run_dir=tmp_path / "x")
    ck["replay"] = tr.replay.state_dict()  # holds the segment-tree objects themselves
    torch.save(ck, last)
    return last


def test_older_checkpoints_load_or_say_how_to_convert_them(tmp_path, capsys):
    from mmtorchrl.cli.convert import main as convert_main

    last = _old_style_checkpoint(tmp_path)
    with pytest.raises(ConfigError, match=r"python -m mmtorchrl.cli.convert .*last.pt --trust") as info:
        load_checkpoint(last)
    assert "\n" not in str(info.value)
    # a best.pt of that form (numpy generator state, no replay) loads as it is
    best = tmp_path / "best.pt"
    ck = torch.load(last, weights_only=False)
    ck.pop("replay")
    torch.save(ck, best)
    assert mmtorchrl.load_policy(best).meta["motor"] == "full_control"
    # converting needs --trust (reading the old file unpickles it), then it resumes like any checkpoint
    with pytest.raises(ConfigError, match="--trust"):
        convert_main([str(last)])
    convert_main([str(last), "--trust"])
    assert "converted:" in capsys.readouterr().out
    torch.load(last, weights_only=True)
    tr = Trainer(cfg("train.logger.backend=none", "train.eval.num_episodes=0", "collector.total_frames=320",
                      f"resume={last}"), run_dir=tmp_path / "y")
    assert tr.frames == 256 and len(tr.replay) > 0
    assert tr.run()["frames"] == 320


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", b"not a torch file at all\n"])
def test_empty_truncated_or_foreign_pt_files_are_one_line(tmp_path, content):
    f = tmp_path / "bad.pt"
    f.write_bytes(content)
    for call in (lambda: load_checkpoint(f), lambda: mmtorchrl.load_policy(f)):
        with pytest.raises(ConfigError, match=r"bad.pt.*(empty, truncated or not a torch file)") as info:
            call()
        assert "\n" not in str(info.value)
    good = tmp_path / "good.pt"
    save_checkpoint(good, {"frames": 1})
    good.write_bytes(good.read_bytes()[: good.stat().st_size // 2])  # cut in half
    with pytest.raises(ConfigError, match="empty, truncated or not a torch file"):
        load_checkpoint(good)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(2)}, foreign)
    with pytest.raises(ConfigError, match="not an mmtorchrl checkpoint"):
        mmtorchrl.load_policy(foreign)


def test_a_full_disk_or_unwritable_folder_is_one_line_and_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    import mmtorchrl.agents.checkpoint as checkpoint

    tr = Trainer(cfg("train.logger.backend=none", "train.eval.num_episodes=0", "collector.total_frames=512",
                      "train.checkpoint.every_frames=256"), run_dir=tmp_path)
    real_save = torch.save
    saves = []

    def fill_the_disk(obj, f, *a, **k):  # the first checkpoint is written; the second runs out of space half-way
        saves.append(1)
        if len(saves) == 1:
            return real_save(obj, f, *a, **k)
        buf = io.BytesIO()
        real_save(obj, buf)
        f.write(buf.getvalue()[: len(buf.getvalue()) // 2])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(checkpoint.torch, "save", fill_the_disk)
    with pytest.raises(ConfigError) as info:
        tr.run()
    msg = str(info.value)
    assert "\n" not in msg and "No space left on device" in msg and "unchanged" in msg, msg
    ck = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert ck["frames"] == 256
    assert [p.name for p in (tmp_path / "checkpoints").iterdir()] == ["last.pt"]  # no temporary file left
    monkeypatch.setattr(checkpoint.torch, "save", real_save)
    blocked = tmp_path / "blocked"
    blocked.mkdir()
    (blocked / "checkpoints").write_text("a file where the checkpoints folder should be")
    tr = Trainer(cfg("train.logger.backend=none", "train.eval.num_episodes=0"), run_dir=blocked)
    with pytest.raises(ConfigError, match=r"checkpoint: cannot write .*last.pt") as info:
        tr.run()
    assert "\n" not in str(info.value)


def test_a_non_finite_loss_stops_the_run_in_one_line_and_never_writes_a_nan_checkpoint(tmp_path):
    run = tmp_path / "run"
    train(cfg("train.logger.backend=none", "collector.total_frames=256"), run_dir=run)
    good = {k: load_checkpoint(run / "checkpoints" / k) for k in ("last.pt", "best.pt")}
    # a learning rate so large that one Adam step sends the weights to inf: the next loss is NaN
    tr = Trainer(cfg("train.logger.backend=none", "collector.total_frames=1024", "agent.lr_actor=1e30",
                      "agent.lr_critic=1e30", f"resume={run}"), run_dir=tmp_path / "new")
    with pytest.raises(NonFiniteError) as info:
        tr.run()
    msg = str(info.value)
    assert "\n" not in msg and "non-finite" in msg and "update" in msg and "frame" in msg, msg
    assert "checkpoints/last.pt (frame 256) is the last good state" in msg and "agent.lr_critic=1e+30" in msg
    for k, ck in good.items():
        now = load_checkpoint(run / "checkpoints" / k)
        assert now["frames"] == ck["frames"]
        assert all(torch.isfinite(v).all() for v in now["actor"].values())
    # weights that turn non-finite while the loss stays finite are caught before anything is saved
    tr = Trainer(cfg("train.logger.backend=none", "collector.total_frames=1024", f"resume={run}"),
                 run_dir=tmp_path / "new2")
    update = tr.update

    def poisoned():  # the last update of a batch (2 a batch) leaves a NaN weight
        rec = update()
        if tr.updates % 2 == 0:
            with torch.no_grad():
                next(tr.actor.parameters()).fill_(float("nan"))
        return rec

    tr.update = poisoned
    with pytest.raises(NonFiniteError, match="network weights after update"):
        tr.run()
    assert load_checkpoint(run / "checkpoints" / "last.pt")["frames"] == 256


def _train_py(args, cwd):
    env = dict(os.environ, RL_WARNINGS="0")
    return subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _actor(path):
    return torch.load(path, weights_only=True)["actor"]


@pytest.mark.slow
def test_kill_9_at_a_random_moment_then_resume_alone_finishes_the_run_as_launched(tmp_path):
    """A run killed with SIGKILL (no handler runs) at a random moment after its first checkpoint, also
    while a checkpoint is being written: last.pt loads, `train.py resume=<run dir>` with no other
    override finishes the run at its own total frames with its own settings, no temporary file is
    left, and the result is the one any resume from that checkpoint gives (same numbers)."""
    run = tmp_path / "run"
    # 4096 frames: on an idle 2-core machine ~3 s of training after the first checkpoint, so the kill lands in
    # training (the final checkpoint, then the summary and plots, come later)
    total = 4096
    launched = TINY + ["motor=rotor", f"collector.total_frames={total}", "train.checkpoint.every_frames=64",
                       "train.eval.every_frames=0", "train.logger.backend=none", f"hydra.run.dir={run}"]
    p = _train_py(launched, tmp_path)
    last = run / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and p.poll() is None and not last.exists():
        time.sleep(0.05)
    time.sleep(random.Random().uniform(0.0, 1.0))  # a random moment: between writes or during one
    assert p.poll() is None, p.communicate()[0][-3000:]
    p.send_signal(signal.SIGKILL)
    p.wait()
    frames = load_checkpoint(last)["frames"]
    assert 64 <= frames < total
    # what a kill during a write leaves: a temporary file beside last.pt, which nothing reads
    (run / "checkpoints" / ".last.pt.tmp999999").write_bytes(b"half a checkpoint")
    twin = tmp_path / "twin"
    shutil.copytree(run, twin)
    q = _train_py([f"resume={run}"], tmp_path)
    out = q.communicate(timeout=300)[0]
    assert q.returncode == 0, out[-3000:]
    ck = load_checkpoint(last)
    assert ck["frames"] == total and ck["meta"]["motor"] == "rotor" and ck["config"]["env"]["num_envs"] == 8
    assert sorted(f.name for f in (run / "checkpoints").iterdir()) == ["best.pt", "last.pt"]
    assert not (run / "outputs").exists() and not (tmp_path / "outputs").exists()  # no second run dir
    # the same checkpoint resumed again (in-process, from the copy) gives the same weights
    tr = Trainer(cfg("motor=rotor", f"collector.total_frames={total}", "train.checkpoint.every_frames=64",
                      "train.eval.every_frames=0", "train.logger.backend=none", f"resume={twin}"), run_dir=twin)
    assert tr.frames == frames
    tr.run()
    a, b = _actor(last), _actor(twin / "checkpoints" / "last.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)
    # overrides given with resume= apply on top of the run's own: a larger total extends it
    q = _train_py([f"resume={run}", f"collector.total_frames={total + 512}"], tmp_path)
    out = q.communicate(timeout=300)[0]
    assert q.returncode == 0, out[-3000:]
    ck = load_checkpoint(last)
    assert ck["frames"] == total + 512 and ck["meta"]["motor"] == "rotor"
    assert f"collector.total_frames={total + 512}" in ck["overrides"]


def test_resume_argv_relaunches_with_the_runs_overrides_and_these_on_top(tmp_path):
    from mmtorchrl.cli.overrides import resume_argv

    run = tmp_path / "run"
    train(cfg("motor=rotor", "train.logger.backend=none", "train.eval.num_episodes=0"), run_dir=run,
          overrides=["motor=rotor", "motor.R=3", "+extra.note=1", "collector.total_frames=256"])
    assert resume_argv(["motor=rotor"]) == ["motor=rotor"]  # no resume=: the command line as it is
    got = resume_argv(["-c", "job", f"resume={run}", "collector.total_frames=512", "extra.note=2"])
    assert got == ["-c", "job", "motor=rotor", "motor.R=3", f"resume={run}", "collector.total_frames=512",
                   "++extra.note=2", f"hydra.run.dir={run.resolve()}", "hydra.output_subdir=null"]
    # a checkpoint file outside a run dir: its overrides, Hydra's own run dir for the launch
    lone = tmp_path / "lone.pt"
    shutil.copy(run / "checkpoints" / "last.pt", lone)
    assert resume_argv([f"resume={lone}"])[-1] == f"resume={lone}"
    # a checkpoint without saved overrides: the run dir's .hydra/overrides.yaml
    ck = torch.load(run / "checkpoints" / "last.pt", weights_only=True)
    ck.pop("overrides")
    torch.save(ck, run / "checkpoints" / "last.pt")
    (run / ".hydra").mkdir()
    (run / ".hydra" / "overrides.yaml").write_text("- motor=translator\n- hydra.run.dir=somewhere\n- resume=x\n")
    assert resume_argv([f"resume={run}"])[:2] == ["motor=translator", f"resume={run}"]
    with pytest.raises(ConfigError, match="no such file"):
        resume_argv([f"resume={tmp_path / 'nothing'}"])
