"""train.py's command line in subprocesses: a run and a multirun, kill + resume, SIGTERM, run dir names."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from helpers import ROOT, TINY, cfg

import mmtorchrl
from mmtorchrl.agents.checkpoint import load_checkpoint


def _cli(args, **kw):
    env = dict(os.environ, RL_WARNINGS="0")
    return subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=kw.pop("cwd", ROOT), env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


@pytest.mark.slow
def test_cli_kill_midway_and_resume(tmp_path):
    run = tmp_path / "run"
    args = TINY + ["collector.total_frames=100000", "train.eval.every_frames=0", f"hydra.run.dir={run}"]
    p = _cli(args)
    last = run / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and p.poll() is None:
        if last.exists() and load_checkpoint(last)["frames"] >= 256:
            break
        time.sleep(0.5)
    assert p.poll() is None, p.communicate()[0][-3000:]
    p.send_signal(signal.SIGKILL)
    p.wait()
    ck = load_checkpoint(last)
    frames = ck["frames"]
    assert frames >= 256
    # resume in-process up to frames + 256: counters and the replay memory carry on
    conf = cfg("collector.total_frames=%d" % (frames + 256), f"resume={last}", "train.logger.backend=none")
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(conf, run_dir=run)
    assert tr.frames == frames and tr.updates == ck["updates"] and tr.curriculum.episodes == ck["curriculum"]["episodes"]
    # networks, targets, optimisers, exploration scale and random streams are the checkpoint's
    state = tr.loss.state_dict()
    assert all(torch.equal(state[k], v) for k, v in ck["loss"].items())
    assert tr.opt_actor.state_dict()["state"].keys() == ck["opt_actor"]["state"].keys()
    assert all(torch.equal(a["exp_avg"], b["exp_avg"]) for a, b in
               zip(tr.opt_critic.state_dict()["state"].values(), ck["opt_critic"]["state"].values()))
    assert torch.equal(tr.ou.eps, ck["ou"]["eps"]) and float(tr.ou.eps) < 1.0  # annealed, not restarted
    assert torch.equal(tr.env.rng.get_state(), ck["rng"]["env"])
    assert torch.equal(torch.get_rng_state(), ck["rng"]["torch"])
    size0 = len(tr.replay)
    assert size0 > 0
    s = tr.run()
    assert s["frames"] == frames + 256
    assert s["replay_size"] >= size0
    assert tr.history[0]["frames"] == frames + 64
    assert load_checkpoint(last)["frames"] == frames + 256


@pytest.mark.slow
def test_cli_sigterm_saves_exits_143_and_names_the_resume_command(tmp_path):
    """SIGTERM (a cluster's pre-emption notice): last.pt saved, exit status 128 + 15 (a scheduler sees
    a stopped run, not a finished one), and the hint is `resume=<run dir>`: the checkpoint holds the
    run's own overrides."""
    run = tmp_path / "run"
    p = _cli(TINY + ["motor=rotor", "collector.total_frames=100000", "train.eval.every_frames=0", f"hydra.run.dir={run}"])
    last = run / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and p.poll() is None and not last.exists():
        time.sleep(0.5)
    assert p.poll() is None, p.communicate()[0][-3000:]
    p.send_signal(signal.SIGTERM)
    out = p.communicate(timeout=240)[0]
    assert p.returncode == 128 + signal.SIGTERM, out[-3000:]
    hint = [line for line in out.splitlines() if line.startswith("stopped at")]
    assert len(hint) == 1 and "continue with python train.py " in hint[0], out[-3000:]
    assert hint[0].endswith(f"continue with python train.py resume={run}")
    assert {"motor=rotor", "env.num_envs=8"} <= set(load_checkpoint(last)["overrides"])
    assert "best_eval_success=-1" not in out
    assert load_checkpoint(last)["meta"]["motor"] == "rotor"


@pytest.mark.slow
def test_a_map_file_names_the_run_dir_by_its_stem_not_its_path(tmp_path):
    """world=map world.name=<path>: the default run dir is outputs/..._map_<stem>_... (it held the whole
    path: a chain of nested folders), and world_tag leaves the named worlds alone."""
    import numpy as np

    from mmtorchrl.envs.factory import world_tag

    assert world_tag("square_channel") == "square_channel" and world_tag("maps/maze.png") == "map_maze"
    assert world_tag("C:\\maps\\maze.v2.npy") == "map_maze.v2" and world_tag("/data/maps/room/") == "map_room"
    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    np.save(tmp_path / "maze.npy", grid)
    p = _cli(TINY + ["world=map", f"world.name={tmp_path / 'maze.npy'}", "env.sensor_size=12",
                     "train.eval.every_frames=0", "collector.total_frames=64"], cwd=tmp_path)
    out = p.communicate(timeout=240)[0]
    assert p.returncode == 0, out[-3000:]
    runs = [d.name for d in (tmp_path / "outputs").iterdir()]
    assert runs == ["full_control_R1.0_lamNone_map_maze_navigation_seed0"], runs


@pytest.mark.slow
def test_cli_run_and_multirun(tmp_path):
    single = tmp_path / "single"
    p = _cli(TINY + ["train.eval.every_frames=0", f"hydra.run.dir={single}"])
    out = p.communicate(timeout=240)[0]
    assert p.returncode == 0, out[-3000:]
    assert (single / "checkpoints" / "last.pt").exists()
    # the run ends with its report (at most 12 lines), also in summary.json
    report = out[out.index("trained full-control, free space, task navigation: 256 frames"):].strip().splitlines()
    assert len(report) <= 12 and any("transport towards (1000, 0), 100 runs x 50 tau" in x for x in report), out
    assert any(x.strip() == f"tensorboard --logdir {single}" for x in report)
    assert json.loads((single / "summary.json").read_text())["figures"]["transport"]["n"] == 100
    sweep = tmp_path / "sweep"
    p = _cli(["-m", "motor=rotor", "motor.R=1,3", "env.lam=0.194"] + TINY[:-1] +
             ["train.eval.every_frames=0", "collector.total_frames=128", f"hydra.sweep.dir={sweep}"])
    out = p.communicate(timeout=300)[0]
    assert p.returncode == 0, out[-3000:]
    runs = sorted(d.name for d in sweep.iterdir() if d.is_dir() and not d.name.startswith("."))
    assert runs == ["0_rotor_R1_lam0.194_free_space_navigation_seed0", "1_rotor_R3_lam0.194_free_space_navigation_seed0"]
    # one line per run, then the sweep's table (mmtorchrl.cli.sweep)
    assert all(f"{sweep / r}: 128 frames, success " in out for r in runs), out
    rows = [x for x in out.splitlines() if x.startswith("| ")]
    assert rows[0].startswith("| run | frames | success | transport v_max |"), out
    assert [r.split(" | ")[0][2:] for r in rows[1:] if not r.startswith("|---")] == runs
    for r in runs:
        assert mmtorchrl.load_policy(sweep / r / "checkpoints" / "last.pt").meta["R"] in (1.0, 3.0)
    # a fresh run or sweep into those dirs is refused before Hydra rewrites their .hydra/ (config, overrides)
    kept = {f: f.read_bytes() for f in [*(tmp_path / "single" / ".hydra").iterdir(), *(sweep / runs[0] / ".hydra").iterdir()]}
    for args, field in ((["motor=translator", f"hydra.run.dir={tmp_path / 'single'}"], "hydra.run.dir"),
                        (["-m", "motor=rotor", "motor.R=1,3", f"hydra.sweep.dir={sweep}"], "hydra.sweep.dir")):
        p = _cli(args)
        out = p.communicate(timeout=120)[0]
        assert p.returncode == 2 and out.strip().startswith(f"error: {field}: ") and "already holds" in out, out[-2000:]
        assert len(out.strip().splitlines()) == 1, out
    assert all(f.read_bytes() == b for f, b in kept.items())
