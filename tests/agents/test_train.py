"""Training end to end in-process: tiny runs for each motor/task and a channel world, determinism,
evaluation of the target actor, resume and stop requests, the exploration noise and the target updates.
The command line of train.py is tested in tests/cli/test_train_cli.py, imitation in test_imitation.py,
learning in test_train_learning.py."""
import os
import signal

import pytest
import torch
from helpers import ROOT, cfg

import mmtorchrl
from mmtorchrl.agents.checkpoint import load_checkpoint
from mmtorchrl.agents.trainer import train
from mmtorchrl.envs import MotorEnv


@pytest.mark.parametrize("overrides", [
    [],  # the quick subset runs this one; the others add a motor, a world, an encoder or a loss each
    pytest.param(["motor=translator", "task=localization"], marks=pytest.mark.slow),
    pytest.param(["motor=rotor", "motor.R=5", "world=square_channel", "env.sensor_size=12"], marks=pytest.mark.slow),
    pytest.param(["world=cross_channel", "agent.encoder=mlp_sensor"], marks=pytest.mark.slow),
    pytest.param(["world=square_channel", "agent.encoder=cnn_small"], marks=pytest.mark.slow),
    pytest.param(["task=timed_arrival", "agent=td3"], marks=pytest.mark.slow),
    pytest.param(["world=square_channel", "env.sensor_size=12"], marks=pytest.mark.slow),  # the paper's conv net
], ids=["full_control", "translator-localization", "rotor-square_channel", "cross_channel-mlp_sensor", "square_channel-cnn_small",
        "timed_arrival-td3", "square_channel-cnn"])
def test_tiny_runs_log_checkpoint_and_load(tmp_path, overrides):
    s = train(cfg(*overrides), run_dir=tmp_path)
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
    a = train(cfg("train.logger.backend=none"), run_dir=tmp_path / "a")["history"]
    b = train(cfg("train.logger.backend=none"), run_dir=tmp_path / "b")["history"]
    c = train(cfg("train.logger.backend=none", "env.seed=1"), run_dir=tmp_path / "c")["history"]
    first = [(h["critic_loss"], h["actor_loss"]) for h in a if "critic_loss" in h]
    assert first and first == [(h["critic_loss"], h["actor_loss"]) for h in b if "critic_loss" in h]
    assert first != [(h["critic_loss"], h["actor_loss"]) for h in c if "critic_loss" in h]


@pytest.mark.slow
def test_eval_target_actor_picks_best_of_both_and_leaves_training_alone(tmp_path):
    """train.eval.target_actor evaluates the loss's target actor beside the online one (eval_target/),
    best.pt records which won (ship.actor=best exports that one), and the training itself is untouched:
    the same losses and the same last.pt weights as without it."""
    from mmtorchrl.agents import runlog
    from mmtorchrl.agents.checkpoint import export_policy, target_actor_weights

    over = ("train.eval.every_frames=64", "collector.total_frames=448")
    a = train(cfg(*over, "train.logger.backend=none", "train.eval.target_actor=false"), run_dir=tmp_path / "a")
    b = train(cfg(*over, "train.eval.target_actor=true"), run_dir=tmp_path / "b")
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
    from mmtorchrl.agents.selection import ModelSelection

    rule = ModelSelection(None, criterion="success", terminates_on_arrival=True)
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


@pytest.mark.slow
def test_eval_window_rate_and_window_criterion(tmp_path):
    """Timed arrival: the training evaluation reports window_rate = the fraction of its episodes arriving
    within [T_c, T_c + train.eval.window] (checked against runs whose arrival times are known), train.eval.min_distance =
    max_distance puts every evaluation goal at that distance, and train.eval.criterion=window picks best.pt
    by it; the criterion outside timed arrival and a min_distance below the threshold are one-line errors."""
    from mmtorchrl.agents.selection import FixedEvalSet
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.errors import ConfigError

    conf = cfg("task=timed_arrival", "task.T_c=0.3", "train.eval.min_distance=2.0", "train.eval.max_distance=2.0",
               "train.eval.criterion=window", "train.eval.num_episodes=16", "env.max_steps=20")
    tr = Trainer(conf, run_dir=tmp_path)
    d = (tr.selection.eval_set.goal - tr.selection.eval_set.pose[:, :2]).norm(dim=-1)
    torch.testing.assert_close(d, torch.full_like(d, 2.0))
    tr.run()
    evals = [h for h in tr.history if "eval/window_rate" in h]
    assert len(evals) == 2
    assert tr.selection.best_window == max(h["eval/window_rate"] for h in evals)
    # window_rate by hand: noise-free full control facing its goal at full speed (2a per control step) arrives
    # 3.5a away at t = 0.2 tau and 30a away at t = 1.5 tau; with T_c = 0.1 the first is in [T_c, T_c + 1], the
    # second late (a success, not in the window); with T_c = 0.3 the first is early (neither)
    import mmtorchrl

    def run(T_c, dist, window=1.0):
        c = cfg("task=timed_arrival", f"task.T_c={T_c}", "env.brownian=false")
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
    assert Trainer(cfg("task=timed_arrival", "train.eval.window=1.5"), run_dir=tmp_path / "w").selection.eval_set.window == 1.5
    for bad in ("0", "-1", "wide"):
        with pytest.raises(ConfigError, match="train.eval.window"):
            Trainer(cfg("task=timed_arrival", f"train.eval.window={bad}"), run_dir=tmp_path / "w2")
    with pytest.raises(ConfigError, match="train.eval.criterion"):
        Trainer(cfg("train.eval.criterion=window"), run_dir=tmp_path / "b")
    with pytest.raises(ConfigError, match="train.eval.min_distance"):
        Trainer(cfg("train.eval.min_distance=0.5"), run_dir=tmp_path / "c")


@pytest.mark.slow
def test_train_threads_hold_after_numba_kernels_ran(tmp_path):
    # numba's OpenMP layer shares torch's libgomp: launching it can reset torch to one thread per
    # core, and two 1-thread trainings on two cores would each spin a second thread (~10x slower)
    from mmtorchrl.physics.obstacles import _HAVE_NUMBA
    before = torch.get_num_threads()
    try:
        train(cfg("world=square_channel", "env.sensor_size=12", "train.threads=1", "env.backend=auto"),
              run_dir=tmp_path)
        assert torch.get_num_threads() == 1, f"numba available: {_HAVE_NUMBA}"
    finally:
        torch.set_num_threads(before)


def test_update_records_with_different_keys_average_per_key():
    # a batch without demonstrations has no bc_loss: averaging must not need it in every record
    from mmtorchrl.agents.trainer import mean_logs

    out = mean_logs([{"actor_loss": 1.0, "bc_loss": 0.5}, {"actor_loss": 3.0}, {"actor_loss": 2.0, "bc_loss": 1.5}])
    assert out == {"actor_loss": 2.0, "bc_loss": 1.0}
    assert mean_logs([]) == {}


def test_resume_carries_on_in_the_original_run_dir_and_a_fresh_run_never_overwrites_one(tmp_path):
    from mmtorchrl import ConfigError
    from mmtorchrl.agents.trainer import Trainer

    first, other = tmp_path / "first", tmp_path / "other"
    train(cfg("train.logger.backend=none", "train.eval.num_episodes=0"), run_dir=first)
    before = load_checkpoint(first / "checkpoints" / "last.pt")["frames"]
    with pytest.raises(ConfigError, match="already holds a run's checkpoints; resume="):
        Trainer(cfg("train.logger.backend=none"), run_dir=first)  # a fresh run into it: refused
    assert load_checkpoint(first / "checkpoints" / "last.pt")["frames"] == before
    # resume= from a new (Hydra) run dir: the run continues where it was
    tr = Trainer(cfg("collector.total_frames=512", f"resume={first}", "train.logger.backend=none",
                      "train.eval.num_episodes=0"), run_dir=other)
    assert tr.run_dir == first.resolve()
    assert tr.run()["run_dir"] == str(first.resolve())
    assert load_checkpoint(first / "checkpoints" / "last.pt")["frames"] == 512
    assert not (other / "checkpoints").exists()
    with pytest.raises(ConfigError, match="is a policy file .* not a training checkpoint"):
        Trainer(cfg("motor=rotor", "motor.R=1", "task=localization",
                     f"resume={mmtorchrl.agents.checkpoint.PRETRAINED_DIR / 'free_rotor_R1.pt'}"), run_dir=other)


@pytest.mark.slow
def test_resume_with_other_networks_or_loss_is_one_line_and_says_how_to_continue(tmp_path):
    """A resume whose config builds other networks (agent.mlp_hidden) or another loss (agent=td3), or
    another motor, R, lambda or sensor, is one line saying that resume= alone continues the run."""
    from mmtorchrl import ConfigError
    from mmtorchrl.agents.trainer import Trainer

    run = tmp_path / "run"
    train(cfg("motor=rotor", "motor.R=3", "train.logger.backend=none", "train.eval.num_episodes=0"), run_dir=run)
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
            Trainer(cfg(*overrides, f"resume={ck}", "train.logger.backend=none"), run_dir=tmp_path / "new")
        assert msg in str(info.value) and "\n" not in str(info.value), str(info.value)
    assert load_checkpoint(ck)["frames"] == 256  # nothing written over


def test_a_stop_asked_for_during_the_last_batch_leaves_a_finished_run(tmp_path):
    """Ctrl-C arriving while the last batch is collected or trained on: the run finishes as usual and
    reports no stop signal (train.py exits 0, a scheduler does not requeue it)."""
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(cfg("train.eval.num_episodes=0", "train.logger.backend=none"), run_dir=tmp_path)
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

    tr = Trainer(cfg("collector.total_frames=6400", "train.checkpoint.every_frames=0", "train.eval.num_episodes=0",
                      "train.logger.backend=none"), run_dir=tmp_path)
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
    tr2 = Trainer(cfg("collector.total_frames=6400", f"resume={tmp_path}", "train.eval.num_episodes=0",
                       "train.logger.backend=none"), run_dir=tmp_path / "new")
    assert tr2.frames == s["frames"] and len(tr2.replay) == s["replay_size"]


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
    conf = cfg("agent.noise.anneal_frames=1000", "agent.noise.eps_init=0.2", "agent.noise.eps_end=0.02")
    n = 4000
    spec = make_train_env(MotorEnv("full_control", num_envs=n)).action_spec
    centre = torch.tensor([0.0, 0.5])  # the middle of full-control's box [-1, 1] x [0, 1]
    actor = TensorDictModule(lambda obs: centre.expand(obs.shape[0], 2).clone(), in_keys=["obs"], out_keys=["action"])
    policy, ou = make_exploration_policy(conf, actor, spec)
    sigma, theta, dt, eps = conf.agent.noise.sigma, conf.agent.noise.theta, conf.agent.noise.dt, conf.agent.noise.eps_init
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
    assert float(ou.eps) == pytest.approx((conf.agent.noise.eps_init + conf.agent.noise.eps_end) / 2, abs=1e-5)
    ou.step(600)
    assert float(ou.eps) == pytest.approx(conf.agent.noise.eps_end, abs=1e-6)  # and stays there

    big = TensorDictModule(lambda obs: torch.full((obs.shape[0], 2), 5.0), in_keys=["obs"], out_keys=["action"])
    clipped, _ = make_exploration_policy(conf, big, spec)
    with set_exploration_type(ExplorationType.RANDOM):
        a = clipped(TensorDict(obs=torch.zeros(n, 1), is_init=torch.ones(n, 1, dtype=torch.bool), batch_size=[n]))["action"]
    assert spec.is_in(a) and (a <= 1.0).all()

    tr = Trainer(cfg("agent.noise.anneal_frames=512", "train.logger.backend=none"), run_dir=tmp_path)
    tr.run()  # 256 frames collected: the scale is halfway from 1.0 to 0.1
    assert float(tr.ou.eps) == pytest.approx(1.0 - 0.9 * 256 / 512, abs=1e-5)


@pytest.mark.parametrize("agent", ["ddpg", "td3"])
def test_foreach_soft_update_equals_torchrl_soft_update(agent):
    """The trainer's one-call soft update leaves exactly the target parameters torchrl's SoftUpdate
    does, step after step, for every target network of the loss."""
    from torchrl.objectives import SoftUpdate

    from mmtorchrl.agents.factories import ForeachSoftUpdate, make_actor_critic, make_loss, make_net_config
    from mmtorchrl.envs.factory import make_env

    conf = cfg(f"agent={agent}")
    env = make_env(conf)
    losses = []
    for _ in range(2):
        torch.manual_seed(0)
        actor, critic = make_actor_critic(make_net_config(conf, env), "cpu")
        losses.append(make_loss(conf, actor, critic, env.action_spec)[0])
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
    """The paper's beta = agent.tau = 0.01 in the direction the paper means: after one update every target
    parameter is target + 0.01 (source - target), not 0.99 of the way (torchrl's eps = 1 - tau)."""
    from mmtorchrl.agents.factories import make_actor_critic, make_loss, make_net_config
    from mmtorchrl.envs.factory import make_env

    conf = cfg()
    assert conf.agent.tau == 0.01
    env = make_env(conf)
    torch.manual_seed(0)
    actor, critic = make_actor_critic(make_net_config(conf, env), "cpu")
    loss, updater = make_loss(conf, actor, critic, env.action_spec)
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
def test_target_networks_follow_the_online_batchnorm_statistics(agent):
    """encoder=cnn has BatchNorm: torchrl's SoftUpdate copies its running statistics once and then
    drops them (they need no gradient), so the targets normalised with mean 0 / var 1 for the whole
    run. The trainer's updater copies them from the online networks at every update."""
    from mmtorchrl.agents.factories import make_actor_critic, make_loss, make_net_config
    from mmtorchrl.envs.factory import make_env

    conf = cfg(f"agent={agent}", "world=square_channel", "agent.encoder=cnn")
    env = make_env(conf)
    torch.manual_seed(0)
    actor, critic = make_actor_critic(make_net_config(conf, env), "cpu")
    loss, updater = make_loss(conf, actor, critic, env.action_spec)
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


@pytest.mark.parametrize("agent", ["ddpg", "td3"])
def test_preact_penalty_reuses_the_losses_actor_forward(tmp_path, agent):
    """The pre-activation the penalty uses is the one of the loss's actor forward on the sampled batch:
    exactly one forward with a graph is recorded, equal to a fresh pre-activation of that batch."""
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(cfg(f"agent={agent}", "collector.total_frames=128", "train.eval.num_episodes=0",
                     "train.logger.backend=none"), run_dir=tmp_path)  # a run to sample from; its logs play no part
    tr.run()
    batch = tr.replay.sample()
    with tr.actor.module.recording_pre_activation() as pres:
        tr.loss(batch)
    assert len(pres) == 1 and pres[0].requires_grad
    fresh = tr.actor.module.pre_activation(*[batch.get(k) for k in tr.net.in_keys])
    assert torch.allclose(pres[0], fresh, atol=1e-6)
    assert not hasattr(tr.actor.module, "_recorded")  # nothing kept after the block


def test_curriculum_decay_defaults_to_the_motors_conf_and_recipes_override_it(tmp_path):
    """train.curriculum.T_d is ${motor.curriculum_T_d} (conf/motor/*.yaml: 1000 episodes, the translator
    4000), the value the trainer's curriculum decays with; the channel recipes set their own 3000."""
    from hydra import compose, initialize_config_dir

    from mmtorchrl.agents.trainer import Trainer

    for motor, T_d in (("full_control", 1000.0), ("rotor", 1000.0), ("translator", 4000.0)):
        c = cfg(f"motor={motor}", "train.eval.num_episodes=0")
        assert c.train.curriculum.T_d == T_d
        assert Trainer(c, run_dir=tmp_path / motor).curriculum.T_d == T_d
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        assert compose("config", overrides=["experiment=square_rotor_R1"]).train.curriculum.T_d == 3000
        assert compose("config", overrides=["experiment=free_translator"]).train.curriculum.T_d == 4000
