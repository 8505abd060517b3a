"""train.py end to end: tiny runs for each motor/task and a channel world, the CLI, a multirun,
kill + resume, determinism. The learning test is in test_train_learning.py."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

import mmtorchrl
from mmtorchrl.agents.checkpoint import load_checkpoint
from mmtorchrl.agents.trainer import train
from mmtorchrl.envs import MotorEnv

ROOT = Path(__file__).resolve().parent.parent
TINY = ["env.num_envs=8", "env.max_steps=10", "collector.frames_per_batch=64", "collector.total_frames=256",
        "collector.updates_per_batch=2", "collector.warmup_transitions=64", "agent.batch_size=16",
        "replay.capacity=4000", "train.eval.every_frames=128", "train.eval.num_episodes=4",
        "train.checkpoint.every_frames=128", "train.logger.progress=false", "agent.mlp_hidden=[32,32]"]


def _cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        return compose("config", overrides=TINY + list(overrides))


@pytest.mark.parametrize("overrides", [
    [],
    ["motor=translator", "task=localization"],
    ["motor=rotor", "motor.R=5", "world=square_channel", "env.sensor_size=12"],
    ["world=cross_channel", "agent.encoder=mlp_sensor"],
    ["world=square_channel", "agent.encoder=cnn_small"],
    ["task=timed_arrival", "agent=td3"],
    ["world=square_channel", "agent.bf16=true", "env.sensor_size=12"],
], ids=["full_control", "translator-localization", "rotor-square_channel", "cross_channel-mlp_sensor", "square_channel-cnn_small",
        "timed_arrival-td3", "square_channel-cnn-bf16"])
def test_tiny_runs_log_checkpoint_and_load(tmp_path, overrides):
    s = train(_cfg(*overrides), run_dir=tmp_path)
    assert s["frames"] == 256 and s["updates"] > 0 and s["episodes"] >= 0
    assert 0.0 <= s["final_eval_success"] <= 1.0
    rec = s["history"][-1]
    for k in ("actor_loss", "critic_loss", "q_mean", "td_error", "curriculum_distance", "noise_scale",
              "time/collect", "time/update", "time/frames_per_s"):
        assert k in rec and rec[k] == rec[k], k  # present and not NaN
    assert list((tmp_path / "tb").glob("events.out.tfevents.*"))
    from mmtorchrl.agents.runlog import _events

    ea = _events(tmp_path)  # what TensorBoard will show, read back from the event file
    scalars = set(ea.Tags()["scalars"])
    for tag in ("train/actor_loss", "train/critic_loss", "train/noise_scale", "time/frames_per_s", "eval/success_rate"):
        assert tag in scalars, (tag, sorted(scalars))
    assert [e.step for e in ea.Scalars("eval/success_rate")][-1] == 256
    assert "eval/policy_map" in ea.Tags()["images"]
    for png in ("learning_curve.png", "policy_map.png"):  # drawn into the run dir at the end
        assert (tmp_path / png).stat().st_size > 10_000, png
    last = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert last["frames"] == 256 and "replay" in last and "curriculum" in last and "opt_actor" in last
    assert "target_actor_network_params" in str(list(last["loss"].keys()))
    for name in ("last.pt", "best.pt"):
        policy = mmtorchrl.load_policy(tmp_path / "checkpoints" / name)
        m = policy.meta
        env = MotorEnv(m["motor"], R=m["R"], world=m["world"], task=m["task"], num_envs=3, sensor_size=m["W"])
        td = policy.check_env(env)(env.reset())
        assert td["action"].shape == (3, env.action_dim)
        assert env.action_spec.is_in(td["action"])


def test_same_seed_same_first_losses(tmp_path):
    a = train(_cfg("train.logger.tensorboard=false"), run_dir=tmp_path / "a")["history"]
    b = train(_cfg("train.logger.tensorboard=false"), run_dir=tmp_path / "b")["history"]
    c = train(_cfg("train.logger.tensorboard=false", "env.seed=1"), run_dir=tmp_path / "c")["history"]
    first = [(h["critic_loss"], h["actor_loss"]) for h in a if "critic_loss" in h]
    assert first and first == [(h["critic_loss"], h["actor_loss"]) for h in b if "critic_loss" in h]
    assert first != [(h["critic_loss"], h["actor_loss"]) for h in c if "critic_loss" in h]


def test_eval_target_actor_picks_best_of_both_and_leaves_training_alone(tmp_path):
    """train.eval.target_actor evaluates the loss's target actor beside the online one (eval_target/),
    best.pt records which won (ship.actor=best exports that one), and the training itself is untouched:
    the same losses and the same last.pt weights as without it."""
    from mmtorchrl.agents import runlog
    from mmtorchrl.agents.checkpoint import export_policy, target_actor_weights

    over = ("train.eval.every_frames=64", "collector.total_frames=448")
    a = train(_cfg(*over, "train.logger.tensorboard=false"), run_dir=tmp_path / "a")
    b = train(_cfg(*over, "train.eval.target_actor=true"), run_dir=tmp_path / "b")
    evals = [h for h in b["history"] if "eval/success_rate" in h]
    assert len(evals) == 7 and all("eval_target/success_rate" in h and "eval_target/return" in h for h in evals)
    assert not any("eval_target/success_rate" in h for h in a["history"])
    success_panel = runlog.learning_curve_figure(tmp_path / "b").axes[0]
    lines = {ln.get_label(): ln for ln in success_panel.get_lines()}
    assert list(lines["evaluation, target actor"].get_ydata()) == pytest.approx(
        [h["eval_target/success_rate"] for h in evals])  # the learning curve shows both actors
    assert [h.get("critic_loss") for h in a["history"]] == [h.get("critic_loss") for h in b["history"]]
    last_a, last_b = (load_checkpoint(tmp_path / r / "checkpoints" / "last.pt") for r in "ab")
    assert all(torch.equal(last_a["actor"][k], last_b["actor"][k]) for k in last_a["actor"])
    # best.pt is the best evaluation over both actors, replayed with the trainer's own rule
    from types import SimpleNamespace

    from mmtorchrl.agents.trainer import Trainer

    rule = Trainer.__new__(Trainer)
    rule.env = SimpleNamespace(task=SimpleNamespace(terminates_on_arrival=True))
    rule.criterion = "success"
    best, best_actor, best_frames = None, None, None
    for h in evals:
        ev = {k: h[f"eval/{k}"] for k in ("success_rate", "return", "mean_arrival_time")}
        ev_t = {k: h[f"eval_target/{k}"] for k in ("success_rate", "return", "mean_arrival_time")}
        ev, which = (ev_t, "target") if rule.beats(ev_t, ev) else (ev, "online")
        if best is None or rule.beats(ev, best):
            best, best_actor, best_frames = ev, which, h["frames"]
    best_pt = load_checkpoint(tmp_path / "b" / "checkpoints" / "best.pt")
    assert (best_pt["best_actor"], best_pt["frames"]) == (best_actor, best_frames) and b["best_actor"] == best_actor
    assert best_pt["best_success"] == best["success_rate"]
    exported = export_policy(tmp_path / "b" / "checkpoints" / "best.pt", tmp_path / "best.pt", actor="best")
    ex = load_checkpoint(exported)
    assert ex["export"]["actor"] == best_pt["best_actor"]
    want = best_pt["actor"] if best_pt["best_actor"] == "online" else target_actor_weights(best_pt["loss"])
    assert all(torch.equal(ex["actor"][k], want[k]) for k in want)


def _cli(args, **kw):
    env = dict(os.environ, RL_WARNINGS="0")
    return subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=kw.pop("cwd", ROOT), env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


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
    cfg = _cfg("collector.total_frames=%d" % (frames + 256), f"resume={last}", "train.logger.tensorboard=false")
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(cfg, run_dir=run)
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


def test_cli_run_and_multirun(tmp_path):
    p = _cli(TINY + ["train.eval.every_frames=0", f"hydra.run.dir={tmp_path / 'single'}"])
    out = p.communicate(timeout=240)[0]
    assert p.returncode == 0, out[-3000:]
    assert (tmp_path / "single" / "checkpoints" / "last.pt").exists()
    sweep = tmp_path / "sweep"
    p = _cli(["-m", "motor=rotor", "motor.R=1,3", "env.lam=0.194"] + TINY[:-1] +
             ["train.eval.every_frames=0", "collector.total_frames=128", f"hydra.sweep.dir={sweep}"])
    out = p.communicate(timeout=300)[0]
    assert p.returncode == 0, out[-3000:]
    runs = sorted(d.name for d in sweep.iterdir() if d.is_dir() and not d.name.startswith("."))
    assert runs == ["0_rotor_R1_lam0.194_free_space_navigation_seed0", "1_rotor_R3_lam0.194_free_space_navigation_seed0"]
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


def test_demonstrations_fill_replay_with_the_planners_actions(tmp_path):
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import make_baseline

    cfg = _cfg("world=square_channel", "agent.encoder=cnn_small", "env.sensor_size=12",
               "collector.demo_frames=128", "collector.demo_noise=0.3", "agent.bc_weight=1.0")
    tr = Trainer(cfg, run_dir=tmp_path)
    s = tr.run()
    assert s["frames"] == 256
    demo_recs = [h for h in tr.history if h["demo"] == 1.0]
    assert [h["frames"] for h in demo_recs] == [64, 128]  # the first 128 frames came from the demonstrator
    # at the curriculum's final distance, which the demonstrations do not advance
    assert all(h["curriculum_distance"] == tr.env.world_size for h in demo_recs)
    assert tr.history[2]["curriculum_distance"] < tr.env.world_size
    assert any("bc_loss" in h for h in tr.history)
    data = tr.replay[: len(tr.replay)]
    demo = data["demo"].reshape(-1) & ~data["relabelled"].reshape(-1)
    assert 0 < int(demo.sum()) < len(tr.replay) and bool((~data["demo"]).any())
    # demo_action is the planner's clean action for the stored state; the executed action carries the noise
    d = data[demo]
    planner = make_baseline(tr.env)
    clean = planner(d.select("pose", "desired_goal").clone())["action"]
    torch.testing.assert_close(d["demo_action"], clean)
    assert not torch.allclose(d["action"], d["demo_action"])
    # the BC term is the mean squared action error over exactly those transitions
    bc = tr._bc_loss(data)
    a = tr.actor.module(*[d[k] for k in tr.net.in_keys])
    torch.testing.assert_close(bc, (a - d["demo_action"]).pow(2).sum(-1).mean())


def test_demo_label_labels_the_policys_own_frames(tmp_path):
    """collector.demo_label=true (DAgger-style): after the demonstrations the policy acts, and every one of
    its stored (unrelabelled) transitions carries the demonstrator's clean action for that state, so
    behaviour cloning covers them; without demonstration frames it labels from the first frame."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import make_baseline

    tr = Trainer(_cfg("collector.demo_frames=64", "collector.demo_noise=0.3", "agent.bc_weight=1.0",
                      "collector.demo_label=true"), run_dir=tmp_path)
    tr.run()
    assert [h["demo"] for h in tr.history] == [1.0, 0.0, 0.0, 0.0]  # 64 demonstrator frames, then the policy
    data = tr.replay[: len(tr.replay)]
    own = data[~data["relabelled"].reshape(-1)]
    assert bool(own["demo"].all())  # labelled, demonstrator's and policy's frames alike
    clean = make_baseline(tr.env)(own.select("pose", "desired_goal").clone())["action"]
    torch.testing.assert_close(own["demo_action"], clean)
    # the policy's frames act with the actor (+ its OU noise), not the demonstrator: actions differ from labels
    assert not torch.allclose(own["action"], own["demo_action"])
    tr2 = Trainer(_cfg("agent.bc_weight=1.0", "collector.demo_label=true"), run_dir=tmp_path / "b")
    tr2.run()
    assert any("bc_loss" in h for h in tr2.history)


def test_bc_pretrain_clones_the_demonstrator_then_evaluates(tmp_path):
    """agent.bc_pretrain_updates: after the last demonstration batch the actor takes that many pure BC
    steps on BC's buffer (its error to the demonstrator's actions falls well below the untrained actor's),
    the target actor is set to it, and that actor is evaluated at once (off the every_frames schedule);
    without the buffer or the demonstrations it is a one-line error."""
    from mmtorchrl.agents.checkpoint import target_actor_weights
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.errors import ConfigError

    over = ("collector.demo_frames=192", "collector.demo_noise=0.1", "agent.bc_weight=1.0",
            "replay.bc_capacity=1000", "train.eval.every_frames=1000", "collector.updates_per_batch=1")
    tr = Trainer(_cfg(*over, "collector.total_frames=192"), run_dir=tmp_path / "plain")
    tr.run()
    data = tr.bc_replay[:]
    err = lambda t: (t.actor.module(*[data[k] for k in t.net.in_keys]) - data["demo_action"]).pow(2).sum(-1).mean().item()  # noqa: E731
    before = err(tr)
    tr2 = Trainer(_cfg(*over, "agent.bc_pretrain_updates=300", "collector.total_frames=256"), run_dir=tmp_path / "pre")
    tr2.run()
    rec = [h for h in tr2.history if "bc_pretrain_loss" in h]
    assert len(rec) == 1 and rec[0]["frames"] == 192  # once, on the last demonstration batch
    assert "eval/success_rate" in rec[0]  # evaluated there although every_frames is 1000
    assert [h["frames"] for h in tr2.history if "eval/success_rate" in h] == [192, 256]  # then only at the end
    after = err(tr2)  # (the policy's one batch moved it a little after the pretraining)
    assert after < 0.5 * before, (before, after)
    pre = Trainer(_cfg(*over, "agent.bc_pretrain_updates=50", "collector.total_frames=192"), run_dir=tmp_path / "t")
    pre.run()
    tgt, own = target_actor_weights(pre.loss.state_dict()), pre.actor.module.state_dict()
    assert tgt and set(tgt) <= set(own)
    for k, v in tgt.items():  # the last batch's pretraining ended the run: the target actor is the actor
        torch.testing.assert_close(v, own[k])
    with pytest.raises(ConfigError, match="agent.bc_pretrain_updates"):
        Trainer(_cfg(*over[:3], "agent.bc_pretrain_updates=10"), run_dir=tmp_path / "bad")
    with pytest.raises(ConfigError, match="agent.bc_pretrain_updates"):
        Trainer(_cfg("collector.demo_label=true", "agent.bc_weight=1.0", "replay.bc_capacity=100",
                     "agent.bc_pretrain_updates=10"), run_dir=tmp_path / "bad2")


def test_total_frames_equal_to_demo_frames_ends_right_after_the_pretraining(tmp_path):
    """square_full_control's `collector.total_frames: ${collector.demo_frames}`: with demo_frames not a whole
    number of batches the run still takes every demonstration batch (rounded up), pretrains, evaluates and
    stops there, with no frame of the policy's own; the same run as total_frames set to that rounded-up count."""
    from mmtorchrl.agents.trainer import Trainer

    over = ("collector.demo_frames=160", "collector.demo_noise=0.1", "agent.bc_weight=1.0", "replay.bc_capacity=1000",
            "agent.bc_pretrain_updates=20", "train.eval.every_frames=1000", "collector.updates_per_batch=1")
    interp = Trainer(_cfg(*over, "collector.total_frames=${collector.demo_frames}"), run_dir=tmp_path / "interp")
    assert interp.cfg.collector.total_frames == 160
    interp.run()
    literal = Trainer(_cfg(*over, "collector.total_frames=192"), run_dir=tmp_path / "literal")
    literal.run()
    for tr in (interp, literal):
        assert tr.frames == 192 and [h["demo"] for h in tr.history] == [1.0, 1.0, 1.0]  # 3 batches of 64, all demos
        assert "bc_pretrain_loss" in tr.history[-1] and "eval/success_rate" in tr.history[-1]
    a, b = interp.actor.module.state_dict(), literal.actor.module.state_dict()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)


def test_bc_buffer_holds_the_labelled_real_transitions(tmp_path):
    """replay.bc_capacity > 0: behaviour cloning samples its own uniform batch from a buffer of exactly the
    labelled real transitions (demonstrations, then with demo_label the policy's own states; no hindsight
    copies), each with the demonstrator's clean action; last.pt carries it and a resume restores it; without
    agent.bc_weight the buffer is a one-line error."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import make_baseline
    from mmtorchrl.errors import ConfigError

    over = ("collector.demo_frames=64", "collector.demo_noise=0.3", "agent.bc_weight=1.0", "replay.bc_capacity=1000")
    tr = Trainer(_cfg(*over), run_dir=tmp_path)
    tr.run()
    assert len(tr.bc_replay) == 64  # the demonstrator's frames only: the policy's frames carry no label
    own = tr.bc_replay[:]
    assert set(own.exclude("index").keys()) == set(tr.net.in_keys) | {"demo_action"}
    # the replay's real demonstration transitions are among them, with the same labels (the replay holds
    # only the episodes the hindsight relabeller has finished; BC's buffer takes every labelled frame at once)
    data = tr.replay[: len(tr.replay)]
    real = data[data["demo"].reshape(-1) & ~data["relabelled"].reshape(-1)]
    key = lambda td: set(map(tuple, torch.cat([td["target"], td["demo_action"]], -1).tolist()))  # noqa: E731
    assert len(real) and key(real) <= key(own)
    assert any("bc_loss" in h for h in tr.history)
    # BC's batch is agent.batch_size transitions of this buffer, not the replay batch's few demonstrations
    torch.manual_seed(3)
    bc = tr._bc_loss(data[:0])
    torch.manual_seed(3)
    b = tr.bc_replay.sample()
    assert b.shape[0] == int(tr.cfg.agent.batch_size)
    a = tr.actor.module(*[b[k] for k in tr.net.in_keys])
    torch.testing.assert_close(bc, (a - b["demo_action"]).pow(2).sum(-1).mean())
    # with demo_label the policy's own states are labelled too: every real frame lands in it
    tr2 = Trainer(_cfg(*over, "collector.demo_label=true"), run_dir=tmp_path / "label")
    tr2.run()
    assert len(tr2.bc_replay) == 256
    lab = tr2.bc_replay[:]
    pose_free = make_baseline(tr2.env)  # labels are the planner's clean actions: check on the replay's copies
    d = tr2.replay[: len(tr2.replay)]
    d = d[~d["relabelled"].reshape(-1)]
    torch.testing.assert_close(d["demo_action"], pose_free(d.select("pose", "desired_goal").clone())["action"])
    assert len(d) and key(d) <= key(lab)
    # resume: last.pt holds the buffer and a resumed trainer starts from it
    last = tmp_path / "label" / "checkpoints" / "last.pt"
    assert "bc_replay" in load_checkpoint(last)
    tr3 = Trainer(_cfg(*over, "collector.demo_label=true", f"resume={last}"), run_dir=tmp_path / "r")
    assert len(tr3.bc_replay) == 256 and key(tr3.bc_replay[:]) == key(lab)
    with pytest.raises(ConfigError, match="replay.bc_capacity"):
        Trainer(_cfg("replay.bc_capacity=1000"), run_dir=tmp_path / "bad")
    with pytest.raises(ConfigError, match="replay.bc_capacity"):
        Trainer(_cfg(*over[:3], "replay.bc_capacity=-1"), run_dir=tmp_path / "bad2")


def test_eval_window_rate_and_window_criterion(tmp_path):
    """Timed arrival: the training evaluation reports window_rate = the fraction of its episodes arriving
    within [T_c, T_c + train.eval.window] (checked against runs whose arrival times are known), train.eval.min_distance =
    max_distance puts every evaluation goal at that distance, and train.eval.criterion=window picks best.pt
    by it; the criterion outside timed arrival and a min_distance below the threshold are one-line errors."""
    from mmtorchrl.agents.selection import FixedEvalSet
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.errors import ConfigError

    cfg = _cfg("task=timed_arrival", "task.T_c=0.3", "train.eval.min_distance=2.0", "train.eval.max_distance=2.0",
               "train.eval.criterion=window", "train.eval.num_episodes=16", "env.max_steps=20")
    tr = Trainer(cfg, run_dir=tmp_path)
    d = (tr.eval_set.goal - tr.eval_set.pose[:, :2]).norm(dim=-1)
    torch.testing.assert_close(d, torch.full_like(d, 2.0))
    tr.run()
    evals = [h for h in tr.history if "eval/window_rate" in h]
    assert len(evals) == 2
    assert tr.best_window == max(h["eval/window_rate"] for h in evals)
    # window_rate by hand: noise-free full control facing its goal at full speed (2a per control step) arrives
    # 3.5a away at t = 0.2 tau and 30a away at t = 1.5 tau; with T_c = 0.1 the first is in [T_c, T_c + 1], the
    # second late (a success, not in the window); with T_c = 0.3 the first is early (neither)
    import mmtorchrl

    def run(T_c, dist, window=1.0):
        c = _cfg("task=timed_arrival", f"task.T_c={T_c}", "env.brownian=false")
        es = FixedEvalSet(lambda **kw: mmtorchrl.make_env(c, **kw), 4, dist, min_distance=dist, max_steps=30,
                          window=window)
        rel = es.goal - es.pose[:, :2]
        es.pose[:, 2] = torch.atan2(rel[:, 1], rel[:, 0])  # face the goal
        go = lambda td: td.set("action", torch.tensor([[0.0, 1.0]]).expand(td.batch_size[0], 2).clone())  # noqa: E731
        out = es.run(go)
        return out["success_rate"], out["window_rate"]

    assert run(0.1, 3.5) == (1.0, 1.0)
    assert run(0.1, 30.0) == (1.0, 0.0)
    assert run(0.3, 3.5) == (0.0, 0.0)
    assert run(0.1, 30.0, window=1.5) == (1.0, 1.0)  # arrival at 1.5 tau is inside [0.1, 1.6]
    # train.eval.window reaches the evaluation set; a width <= 0 or not a number is a one-line error
    assert Trainer(_cfg("task=timed_arrival", "train.eval.window=1.5"), run_dir=tmp_path / "w").eval_set.window == 1.5
    for bad in ("0", "-1", "wide"):
        with pytest.raises(ConfigError, match="train.eval.window"):
            Trainer(_cfg("task=timed_arrival", f"train.eval.window={bad}"), run_dir=tmp_path / "w2")
    with pytest.raises(ConfigError, match="train.eval.criterion"):
        Trainer(_cfg("train.eval.criterion=window"), run_dir=tmp_path / "b")
    with pytest.raises(ConfigError, match="train.eval.min_distance"):
        Trainer(_cfg("train.eval.min_distance=0.5"), run_dir=tmp_path / "c")


def test_behaviour_cloning_needs_demonstrations(tmp_path):
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.errors import ConfigError

    with pytest.raises(ConfigError, match="agent.bc_weight"):
        Trainer(_cfg("agent.bc_weight=1.0"), run_dir=tmp_path)


def test_demonstrations_from_the_dp_controller(tmp_path, monkeypatch):
    """collector.demo_baseline=dp: the stored demo_action is the DP controller's clean action; an
    unknown kind, or dp in a map, is a one-line error."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.controllers.dp import DPPolicy, DPSettings
    from mmtorchrl.errors import ConfigError

    small = DPSettings(half_width=12.0, spacing=0.5, samples=8)  # a quick table: the wiring is tested here
    monkeypatch.setattr(DPSettings, "for_task", classmethod(lambda cls, task: small))

    cfg = _cfg("motor=rotor", "motor.R=5", "task=timed_arrival", "collector.demo_frames=128",
               "collector.demo_baseline=dp", "agent.bc_weight=1.0")
    tr = Trainer(cfg, run_dir=tmp_path)
    tr.run()
    data = tr.replay[: len(tr.replay)]
    d = data[data["demo"].reshape(-1) & ~data["relabelled"].reshape(-1)]
    assert d.shape[0] > 0
    dp = DPPolicy(tr.env, BaselinePolicy(tr.env, "steer"))
    torch.testing.assert_close(d["demo_action"], dp(d.select("pose", "desired_goal", "time").clone())["action"])
    with pytest.raises(ConfigError, match="collector.demo_baseline"):
        Trainer(_cfg("collector.demo_frames=64", "collector.demo_baseline=oracle", "agent.bc_weight=1.0"),
                run_dir=tmp_path / "b").run()


def test_demonstrations_from_the_channel_dp(tmp_path, monkeypatch):
    """collector.demo_baseline=dp in the square channel: the demonstrator is ChannelHybridPolicy (the
    channel transport DP far ahead, the planner near); the stored demo_action is its clean action. In
    a map without a periodic version it is a one-line error."""
    import numpy as np

    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.controllers.dp_channel import ChannelDPSettings, ChannelHybridPolicy
    from mmtorchrl.errors import ConfigError

    small = ChannelDPSettings(spacing=1.0, headings=8, samples=2, v_levels=3, iters=300)  # the wiring only
    monkeypatch.setattr(ChannelHybridPolicy, "default_settings", small)
    base = ("motor=translator", "env.sensor_size=12", "agent.encoder=cnn_small", "collector.demo_frames=256",
            "collector.demo_baseline=dp", "agent.bc_weight=1.0")
    tr = Trainer(_cfg("world=square_channel", *base), run_dir=tmp_path / "a")
    tr.run()
    data = tr.replay[: len(tr.replay)]
    d = data[data["demo"].reshape(-1) & ~data["relabelled"].reshape(-1)]
    assert d.shape[0] > 0
    ahead = d["desired_goal"][:, 1] - d["pose"][:, 1]
    assert (ahead > small.handover).any() and (ahead <= small.handover).any()  # both branches demonstrated
    hybrid = ChannelHybridPolicy(tr.env, BaselinePolicy(tr.env, "planner"), small)
    torch.testing.assert_close(d["demo_action"], hybrid(d.select("pose", "desired_goal").clone())["action"])
    grid = np.zeros((20, 40), dtype=np.uint8)
    grid[:2] = grid[-2:] = grid[:, :2] = grid[:, -2:] = 1
    np.save(tmp_path / "box.npy", grid)
    with pytest.raises(ConfigError, match="no periodic version") as e:
        Trainer(_cfg("world=map", f"world.name={tmp_path / 'box.npy'}", *base), run_dir=tmp_path / "b").run()
    assert "\n" not in str(e.value)


def test_train_threads_hold_after_numba_kernels_ran(tmp_path):
    # numba's OpenMP layer shares torch's libgomp: launching it used to reset torch to one thread
    # per core, so two 1-thread trainings on two cores each spun a second thread (~10x slower)
    from mmtorchrl.physics.obstacles import _HAVE_NUMBA
    before = torch.get_num_threads()
    try:
        train(_cfg("world=square_channel", "env.sensor_size=12", "train.threads=1", "env.backend=auto"),
              run_dir=tmp_path)
        assert torch.get_num_threads() == 1, f"numba available: {_HAVE_NUMBA}"
    finally:
        torch.set_num_threads(before)


def test_runlog_reads_evaluations_against_frames_and_wall_clock(tmp_path, capsys):
    from mmtorchrl.agents import runlog
    from mmtorchrl.cli import runlog as runlog_cli

    s = train(_cfg(), run_dir=tmp_path)
    hist = runlog.eval_history(tmp_path)
    assert [h["frames"] for h in hist] == [128, 256]
    assert [h["success_rate"] for h in hist] == [r["eval/success_rate"] for r in s["history"] if "eval/success_rate" in r]
    assert 0 <= hist[0]["seconds"] <= hist[1]["seconds"]
    assert runlog.first_reaching(hist, 2.0) is None
    assert runlog.first_reaching(hist, 0.0) == hist[0]
    assert runlog_cli.main([str(tmp_path), "--first", "0"]) == 0
    assert "first evaluation with success >= 0.00: 128 frames" in capsys.readouterr().out
    assert runlog_cli.main([str(tmp_path / "missing")]) == 2
    assert "no TensorBoard folder" in capsys.readouterr().err
    # any logged scalar by frames: the evaluations' success as in the history; an unknown tag names the logged ones
    assert runlog_cli.main([str(tmp_path), "--scalar", "eval/success_rate"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()[2:]
    assert [(int(r.split("|")[1]), float(r.split("|")[2])) for r in rows] == \
        [(h["frames"], pytest.approx(h["success_rate"])) for h in hist]
    assert runlog_cli.main([str(tmp_path), "--scalar", "train/nothing"]) == 2
    err = capsys.readouterr().err
    assert "train/nothing" in err and "eval/success_rate" in err and len(err.strip().splitlines()) == 1
    # the learning curve: its evaluation points are the run's evaluations
    fig = runlog.learning_curve_figure(tmp_path)
    lines = {ln.get_label(): ln for ax in fig.axes for ln in ax.get_lines()}
    ev = lines["evaluation (deterministic, fixed set)"]
    assert list(ev.get_xdata()) == [128, 256]
    assert list(ev.get_ydata()) == pytest.approx([h["success_rate"] for h in hist])
    (tmp_path / "learning_curve.png").unlink()
    assert runlog_cli.main([str(tmp_path), "--plot"]) == 0 and (tmp_path / "learning_curve.png").is_file()


def test_update_records_with_different_keys_average_per_key():
    # a batch without demonstrations has no bc_loss: averaging must not need it in every record
    from mmtorchrl.agents.trainer import mean_logs

    out = mean_logs([{"actor_loss": 1.0, "bc_loss": 0.5}, {"actor_loss": 3.0}, {"actor_loss": 2.0, "bc_loss": 1.5}])
    assert out == {"actor_loss": 2.0, "bc_loss": 1.0}
    assert mean_logs([]) == {}


def test_runlog_sweep_table_rows_per_run_and_mean_over_seeds(tmp_path, capsys):
    from torch.utils.tensorboard import SummaryWriter

    from mmtorchrl.agents import runlog
    from mmtorchrl.cli import runlog as runlog_cli

    for name, vals in {"her0_seed0": [0.2, 0.6], "her0_seed1": [0.4, 1.0], "her0.8_seed0": [0.5]}.items():
        w = SummaryWriter(str(tmp_path / name / "tb"))
        for i, v in enumerate(vals):
            w.add_scalar("eval/success_rate", v, (i + 1) * 100)
        w.close()
    (tmp_path / ".hydra").mkdir()  # a multirun's own folders without tb/ are skipped
    table = runlog.sweep_table(tmp_path).splitlines()
    assert table[0] == "| run | 100 | 200 |"
    assert "| her0_seed1 | 0.40 | 1.00 |" in table
    assert "| her0.8_seed0 | 0.50 | – |" in table
    assert "| her0_seed* (mean of 2) | 0.30 | 0.80 |" in table
    assert not any(r.startswith("| her0.8_seed*") for r in table)  # one seed: no mean row
    assert runlog_cli.main([str(tmp_path)]) == 0 and "her0_seed* (mean of 2)" in capsys.readouterr().out
    assert runlog_cli.main([str(tmp_path), "--plot"]) == 0 and (tmp_path / "sweep_curves.png").stat().st_size > 5_000
    empty = tmp_path / "empty"
    empty.mkdir()
    assert runlog_cli.main([str(empty)]) == 2 and "no run folders" in capsys.readouterr().err
    assert runlog_cli.main([str(tmp_path), "--first", "0.5"]) == 2 and "--first: for one run dir" in capsys.readouterr().err
    untracked = tmp_path / "no_tb_run"  # train.logger.tensorboard=false: a run dir, not a sweep
    (untracked / "checkpoints").mkdir(parents=True)
    assert runlog_cli.main([str(untracked)]) == 2 and "run dir: no TensorBoard folder" in capsys.readouterr().err
    quiet = tmp_path / "quiet_run"
    SummaryWriter(str(quiet / "tb")).close()  # a run that has logged nothing yet
    assert runlog_cli.main([str(quiet)]) == 2 and "logged no evaluations yet" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: --first is a fraction
        runlog_cli.main([str(quiet), "--first", "2"])


@pytest.mark.parametrize("agent", ["ddpg", "td3"])
def test_foreach_soft_update_equals_torchrl_soft_update(agent):
    """The trainer's one-call soft update leaves exactly the target parameters torchrl's SoftUpdate
    does, step after step, for every target network of the loss."""
    from torchrl.objectives import SoftUpdate

    from mmtorchrl.agents.factories import ForeachSoftUpdate, make_actor_critic, make_loss, make_net_config
    from mmtorchrl.envs.factory import make_env

    cfg = _cfg(f"agent={agent}")
    env = make_env(cfg)
    losses = []
    for _ in range(2):
        torch.manual_seed(0)
        actor, critic = make_actor_critic(make_net_config(cfg, env), "cpu")
        losses.append(make_loss(cfg, actor, critic, env.action_spec)[0])
    ours, theirs = ForeachSoftUpdate(losses[0], tau=0.05), SoftUpdate(losses[1], tau=0.05)
    targets = [k for k in losses[0].state_dict() if "target_" in k]
    assert targets
    g = torch.Generator().manual_seed(1)
    for _ in range(4):
        for p0, p1 in zip(losses[0].parameters(), losses[1].parameters()):
            noise = torch.randn(p0.shape, generator=g)
            with torch.no_grad():
                p0.add_(noise)
                p1.add_(noise)
        before = {k: v.clone() for k, v in losses[0].state_dict().items() if k in targets}
        ours.step()
        theirs.step()
        s0, s1 = losses[0].state_dict(), losses[1].state_dict()
        for k in targets:
            assert torch.equal(s0[k], s1[k]), k
        assert any(not torch.equal(before[k], s0[k]) for k in targets)  # it moved


def test_default_target_update_moves_targets_by_tau_towards_the_sources():
    """The paper's beta = agent.tau = 0.01 in the direction SPEC means: after one update every target
    parameter is target + 0.01 (source - target), not 0.99 of the way (torchrl's eps = 1 - tau)."""
    from mmtorchrl.agents.factories import make_actor_critic, make_loss, make_net_config
    from mmtorchrl.envs.factory import make_env

    cfg = _cfg()
    assert cfg.agent.tau == 0.01
    env = make_env(cfg)
    torch.manual_seed(0)
    actor, critic = make_actor_critic(make_net_config(cfg, env), "cpu")
    loss, updater = make_loss(cfg, actor, critic, env.action_spec)
    updater.step()  # torchrl's first step (initialisation checks)
    state = loss.state_dict()
    pairs = [(k, k.replace("target_", "", 1)) for k in state if "target_" in k and k.replace("target_", "", 1) in state]
    assert pairs
    with torch.no_grad():
        for _, src in pairs:
            state[src].add_(1.0)  # move every source parameter away from its target by exactly 1
    state = loss.state_dict()
    before = {k: state[k].clone() for k, _ in pairs}
    sources = {k: state[src].clone() for k, src in pairs}
    updater.step()
    after = loss.state_dict()
    for k, _ in pairs:
        expected = before[k] + 0.01 * (sources[k] - before[k])
        assert torch.allclose(after[k], expected, atol=1e-6), k


@pytest.mark.parametrize("agent", ["ddpg", "td3"])
def test_preact_penalty_reuses_the_losses_actor_forward(tmp_path, agent):
    """The pre-activation the penalty uses is the one of the loss's actor forward on the sampled batch:
    exactly one forward with a graph is recorded, equal to a fresh pre-activation of that batch."""
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(_cfg(f"agent={agent}", "collector.total_frames=128", "train.eval.num_episodes=0"),
                 run_dir=tmp_path)
    tr.run()
    batch = tr.replay.sample()
    with tr.actor.module.recording_pre_activation() as pres:
        tr.loss(batch)
    assert len(pres) == 1 and pres[0].requires_grad
    fresh = tr.actor.module.pre_activation(*[batch.get(k) for k in tr.net.in_keys])
    assert torch.allclose(pres[0], fresh, atol=1e-6)
    assert not hasattr(tr.actor.module, "_recorded")  # nothing kept after the block


def test_runlog_groups_sweep_jobs_by_their_overrides_not_their_names(tmp_path):
    """Jobs whose folder names are equal but for the job number (a swept value the name does not
    show) are averaged per swept value, over seeds only."""
    from torch.utils.tensorboard import SummaryWriter

    from mmtorchrl.agents import runlog

    jobs = [("0.8", 0, [0.2]), ("0.8", 1, [0.4]), ("0.9", 0, [0.6]), ("0.9", 1, [1.0])]
    for num, (her, seed, vals) in enumerate(jobs):
        d = tmp_path / f"{num}_full_control_R1_lamNone_free_space_navigation_seed{seed}"
        w = SummaryWriter(str(d / "tb"))
        w.add_scalar("eval/success_rate", vals[0], 100)
        w.close()
        (d / ".hydra").mkdir()
        (d / ".hydra" / "overrides.yaml").write_text(
            f"- train.threads=1\n- replay.her_ratio={her}\n- env.seed={seed}\n")
    table = runlog.sweep_table(tmp_path).splitlines()
    base = "full_control_R1_lamNone_free_space_navigation_seed*"
    assert f"| {base} [replay.her_ratio=0.8] (mean of 2) | 0.30 |" in table
    assert f"| {base} [replay.her_ratio=0.9] (mean of 2) | 0.80 |" in table
    assert sum("mean of" in r for r in table) == 2


def test_resume_carries_on_in_the_original_run_dir_and_a_fresh_run_never_overwrites_one(tmp_path):
    from mmtorchrl import ConfigError
    from mmtorchrl.agents.trainer import Trainer

    first, other = tmp_path / "first", tmp_path / "other"
    train(_cfg("train.logger.tensorboard=false", "train.eval.num_episodes=0"), run_dir=first)
    before = load_checkpoint(first / "checkpoints" / "last.pt")["frames"]
    with pytest.raises(ConfigError, match="already holds a run's checkpoints; resume="):
        Trainer(_cfg("train.logger.tensorboard=false"), run_dir=first)  # a fresh run into it: refused
    assert load_checkpoint(first / "checkpoints" / "last.pt")["frames"] == before
    # resume= from a new (Hydra) run dir: the run continues where it was
    tr = Trainer(_cfg("collector.total_frames=512", f"resume={first}", "train.logger.tensorboard=false",
                      "train.eval.num_episodes=0"), run_dir=other)
    assert tr.run_dir == first.resolve()
    assert tr.run()["run_dir"] == str(first.resolve())
    assert load_checkpoint(first / "checkpoints" / "last.pt")["frames"] == 512
    assert not (other / "checkpoints").exists()
    with pytest.raises(ConfigError, match="is a policy file .* not a training checkpoint"):
        Trainer(_cfg("motor=rotor", "motor.R=1", "task=localization",
                     f"resume={mmtorchrl.agents.checkpoint.PRETRAINED_DIR / 'free_rotor_R1.pt'}"), run_dir=other)


def test_resume_with_other_networks_or_loss_is_one_line_and_says_how_to_continue(tmp_path):
    """A resume whose config builds other networks (agent.mlp_hidden) or another loss (agent=td3), or
    another motor, R, lambda or sensor, is one line saying that resume= alone continues the run."""
    from mmtorchrl import ConfigError
    from mmtorchrl.agents.trainer import Trainer

    run = tmp_path / "run"
    train(_cfg("motor=rotor", "motor.R=3", "train.logger.tensorboard=false", "train.eval.num_episodes=0"), run_dir=run)
    ck = run / "checkpoints" / "last.pt"
    cases = [(["motor=rotor", "motor.R=3", "agent.mlp_hidden=[16]"],
              "agent.mlp_hidden=[32, 32], config has agent.mlp_hidden=[16]"),
             (["motor=rotor", "motor.R=3", "agent=td3"], "agent.loss='ddpg', config has agent.loss='td3'"),
             ([], f"motor='rotor', config has motor='full_control'; `python train.py "
                  f"resume={ck}` continues it with its own settings"),
             (["motor=rotor", "motor.R=5"], "motor.R=3.0, config has motor.R=5.0"),  # the run dir's name says R3
             (["motor=rotor", "motor.R=3", "env.lam=0.5"], "env.lam=0.18"),
             (["motor=rotor", "motor.R=3", "env.sensor_size=12"], "env.sensor_size=30, config has env.sensor_size=12")]
    for overrides, msg in cases:
        with pytest.raises(ConfigError) as info:
            Trainer(_cfg(*overrides, f"resume={ck}", "train.logger.tensorboard=false"), run_dir=tmp_path / "new")
        assert msg in str(info.value) and "\n" not in str(info.value), str(info.value)
    assert load_checkpoint(ck)["frames"] == 256  # nothing written over


def test_a_stop_asked_for_during_the_last_batch_leaves_a_finished_run(tmp_path):
    """Ctrl-C arriving while the last batch is collected or trained on: the run finishes as usual and
    reports no stop signal (train.py exits 0, a scheduler does not requeue it)."""
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(_cfg("train.eval.num_episodes=0", "train.logger.tensorboard=false"), run_dir=tmp_path)
    update = tr.update

    def update_then_stop():
        if tr.frames >= 256:  # the updates after the last batch (64 frames a batch, 256 in all)
            tr.request_stop(signal.SIGINT)
        return update()

    tr.update = update_then_stop
    s = tr.run()
    assert s["frames"] == 256 and not s["interrupted"] and s["stop_signal"] is None and s["best_eval_success"] is None


def test_ctrl_c_stops_after_the_batch_and_saves_last_pt(tmp_path):
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(_cfg("collector.total_frames=6400", "train.checkpoint.every_frames=0", "train.eval.num_episodes=0",
                      "train.logger.tensorboard=false"), run_dir=tmp_path)
    update = tr.update

    def update_then_ctrl_c():  # a real SIGINT to this process, as Ctrl-C sends it, mid-batch
        if tr.frames >= 128 and not tr.interrupted:
            os.kill(os.getpid(), signal.SIGINT)
        return update()

    tr.update = update_then_ctrl_c
    before = signal.getsignal(signal.SIGINT)
    s = tr.run()
    assert s["interrupted"] and s["stop_signal"] == signal.SIGINT and 128 <= s["frames"] < 6400
    assert signal.getsignal(signal.SIGINT) is before  # the previous handler is back
    ck = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert ck["frames"] == s["frames"] and ck["updates"] == s["updates"] and "replay" in ck
    tr2 = Trainer(_cfg("collector.total_frames=6400", f"resume={tmp_path}", "train.eval.num_episodes=0",
                       "train.logger.tensorboard=false"), run_dir=tmp_path / "new")
    assert tr2.frames == s["frames"] and len(tr2.replay) == s["replay_size"]


def test_demonstrations_from_the_dp_controller_with_its_own_table(tmp_path, monkeypatch):
    """collector.demo_dp: the free-space dp demonstrator's table (DPSettings fields; null = the task's
    default), e.g. objective stay with the transport controller off the grid; the stored demo_action
    is that controller's clean action. Set with another demonstrator or in a channel, it is a one-line
    error."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.controllers.dp import DPPolicy, DPSettings, TransportDPPolicy
    from mmtorchrl.errors import ConfigError

    small = ("collector.demo_dp.half_width=6.0", "collector.demo_dp.spacing=1.0", "collector.demo_dp.samples=4",
             "collector.demo_dp.horizon=1.0")  # a quick table: the wiring is tested here
    cfg = _cfg("motor=translator", "task=localization", "collector.demo_frames=128", "collector.demo_baseline=dp",
               "agent.bc_weight=1.0", "collector.demo_dp.objective=stay", "collector.demo_dp.far=transport", *small)
    tr = Trainer(cfg, run_dir=tmp_path / "a")
    demo = tr._demonstrator().baseline
    assert demo.table.stay and demo.table.s.spacing == 1.0 and isinstance(demo.fallback, TransportDPPolicy)
    tr.run()
    data = tr.replay[: len(tr.replay)]
    d = data[data["demo"].reshape(-1) & ~data["relabelled"].reshape(-1)]
    assert d.shape[0] > 0
    s = DPSettings.resolve("localization", tr.env.params, objective="stay", far="transport", half_width=6.0,
                           spacing=1.0, samples=4, horizon=1.0)
    dp = DPPolicy(tr.env, BaselinePolicy(tr.env, "steer"), s)
    torch.testing.assert_close(d["demo_action"], dp(d.select("pose", "desired_goal").clone())["action"])
    with pytest.raises(ConfigError, match="collector.demo_dp: the free-space DP's table") as e:
        Trainer(_cfg("collector.demo_frames=64", "agent.bc_weight=1.0", "collector.demo_dp.far=transport"),
                run_dir=tmp_path / "b").run()
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match=r"collector.demo_dp: unknown \['grid'\]; allowed: half_width"):
        Trainer(_cfg("collector.demo_frames=64", "collector.demo_baseline=dp", "agent.bc_weight=1.0",
                     "+collector.demo_dp.grid=1.0"), run_dir=tmp_path / "d").run()
    with pytest.raises(ConfigError, match="world='square_channel'"):
        Trainer(_cfg("world=square_channel", "env.sensor_size=12", "collector.demo_frames=64",
                     "collector.demo_baseline=dp", "agent.bc_weight=1.0", "collector.demo_dp.far=transport"),
                run_dir=tmp_path / "c").run()
    for bad, msg in ((["collector.demo_dp.spacing=0"], "collector.demo_dp.spacing: must be a number > 0"),
                     (["collector.demo_dp.half_width=0.5", "collector.demo_dp.spacing=1.0"],
                      "collector.demo_dp.spacing: must be at most collector.demo_dp.half_width"),
                     (["+collector.demo_baseline_params.turn_gain=abc"],
                      "collector.demo_baseline_params.turn_gain: must be a number > 0")):
        with pytest.raises(ConfigError) as e:  # was a ZeroDivisionError / TypeError inside the demonstrator
            Trainer(_cfg("collector.demo_frames=64", "collector.demo_baseline=dp", "agent.bc_weight=1.0", *bad),
                    run_dir=tmp_path / "e").run()
        assert str(e.value).startswith(msg) and "\n" not in str(e.value), str(e.value)


def test_ou_exploration_is_per_env_reset_at_is_init_annealed_and_clipped(tmp_path):
    """The exploration wiring (make_exploration_policy, TorchRL's OU module with agent.noise): one
    independent OU process per env and action dimension, x <- x - theta x dt + sigma sqrt(dt) xi,
    scaled by eps and carried from step to step in the tensordict (as the collector does), restarted
    from zero at is_init; the scale falls linearly from eps_init to eps_end over anneal_frames (the
    trainer steps it by the frames collected); actions stay inside the action spec."""
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from mmtorchrl.agents import make_train_env
    from mmtorchrl.agents.factories import make_exploration_policy
    from mmtorchrl.agents.trainer import Trainer

    # a small scale keeps the clipping to the action box out of the variance checks
    cfg = _cfg("agent.noise.anneal_frames=1000", "agent.noise.eps_init=0.2", "agent.noise.eps_end=0.02")
    n = 4000
    spec = make_train_env(MotorEnv("full_control", num_envs=n)).action_spec
    centre = torch.tensor([0.0, 0.5])  # the middle of full-control's box [-1, 1] x [0, 1]
    actor = TensorDictModule(lambda obs: centre.expand(obs.shape[0], 2).clone(), in_keys=["obs"], out_keys=["action"])
    policy, ou = make_exploration_policy(cfg, actor, spec)
    sigma, theta, dt, eps = cfg.agent.noise.sigma, cfg.agent.noise.theta, cfg.agent.noise.dt, cfg.agent.noise.eps_init
    torch.manual_seed(0)
    td = TensorDict(obs=torch.zeros(n, 1), batch_size=[n])

    def act(is_init):
        td.set("is_init", is_init.reshape(n, 1))
        with set_exploration_type(ExplorationType.RANDOM):
            return (policy(td)["action"] - centre) / eps

    one = sigma * dt ** 0.5  # one increment from zero
    first = act(torch.ones(n, dtype=torch.bool))
    assert first.std(0).numpy() == pytest.approx([one] * 2, rel=0.05)
    noise = [first]
    for _ in range(19):
        noise.append(act(torch.zeros(n, dtype=torch.bool)))
    k = torch.arange(20)
    var20 = one ** 2 * ((1 - theta * dt) ** (2 * k)).sum().item()  # the OU variance after 20 steps
    assert noise[-1].var(0).numpy() == pytest.approx([var20] * 2, rel=0.1)
    lag1 = torch.corrcoef(torch.stack([noise[-2][:, 0], noise[-1][:, 0]]))[0, 1].item()
    assert lag1 > 0.9  # an OU process, not white noise
    assert abs(torch.corrcoef(noise[-1].T)[0, 1].item()) < 0.05  # action dimensions independent
    assert abs(torch.corrcoef(torch.stack([noise[-1][:-1, 0], noise[-1][1:, 0]]))[0, 1].item()) < 0.05  # envs too
    half = torch.arange(n) < n // 2
    again = act(half)  # the first half restarts its episode
    assert again[half].std(0).numpy() == pytest.approx([one] * 2, rel=0.05)
    assert again[~half].std(0).min().item() > 2 * one

    assert float(ou.eps) == pytest.approx(eps)
    ou.step(500)
    assert float(ou.eps) == pytest.approx((cfg.agent.noise.eps_init + cfg.agent.noise.eps_end) / 2, abs=1e-5)
    ou.step(600)
    assert float(ou.eps) == pytest.approx(cfg.agent.noise.eps_end, abs=1e-6)  # and stays there

    big = TensorDictModule(lambda obs: torch.full((obs.shape[0], 2), 5.0), in_keys=["obs"], out_keys=["action"])
    clipped, _ = make_exploration_policy(cfg, big, spec)
    with set_exploration_type(ExplorationType.RANDOM):
        a = clipped(TensorDict(obs=torch.zeros(n, 1), is_init=torch.ones(n, 1, dtype=torch.bool), batch_size=[n]))["action"]
    assert spec.is_in(a) and (a <= 1.0).all()

    tr = Trainer(_cfg("agent.noise.anneal_frames=512", "train.logger.tensorboard=false"), run_dir=tmp_path)
    tr.run()  # 256 frames collected: the scale is halfway from 1.0 to 0.1
    assert float(tr.ou.eps) == pytest.approx(1.0 - 0.9 * 256 / 512, abs=1e-5)


@pytest.mark.parametrize("agent", ["ddpg", "td3"])
def test_target_networks_follow_the_online_batchnorm_statistics(agent):
    """encoder=cnn has BatchNorm: torchrl's SoftUpdate copies its running statistics once and then
    drops them (they need no gradient), so the targets normalised with mean 0 / var 1 for the whole
    run. The trainer's updater copies them from the online networks at every update."""
    from mmtorchrl.agents.factories import make_actor_critic, make_loss, make_net_config
    from mmtorchrl.envs.factory import make_env

    cfg = _cfg(f"agent={agent}", "world=square_channel", "agent.encoder=cnn")
    env = make_env(cfg)
    torch.manual_seed(0)
    actor, critic = make_actor_critic(make_net_config(cfg, env), "cpu")
    loss, updater = make_loss(cfg, actor, critic, env.action_spec)
    updater.step()
    state = loss.state_dict()
    stats = [(k, k.replace("target_", "", 1)) for k in state
             if k.startswith("target_") and "running_" in k and k.replace("target_", "", 1) in state]
    assert len(stats) >= 8  # two BatchNorm layers x mean/var in the actor and each critic
    params = [(k, k.replace("target_", "", 1)) for k in state if k.startswith("target_") and "weight" in k
              and k.replace("target_", "", 1) in state]
    for step in range(3):
        with torch.no_grad():
            for _, src in stats + params:
                state[src].add_(0.5 + step)  # what the online networks' updates do to them
        before = {k: loss.state_dict()[k].clone() for k, _ in params}
        updater.step()
        after = loss.state_dict()
        for k, src in stats:
            assert torch.equal(after[k], after[src]), k  # copied
        for k, src in params:  # parameters still interpolated, not copied
            assert torch.allclose(after[k], before[k] + 0.01 * (after[src] - before[k]), atol=1e-6), k
