"""Imitation: demonstrations by a classical controller, demonstrator labels of the policy's own states,
behaviour cloning (from the replay batch or its own buffer) and behaviour-cloning pretraining."""
import pytest
import torch
from helpers import cfg

from mmtorchrl.agents.checkpoint import load_checkpoint


def test_demonstrations_fill_replay_with_the_planners_actions(tmp_path):
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import make_baseline

    conf = cfg("world=square_channel", "agent.encoder=cnn_small", "env.sensor_size=12",
               "collector.demo_frames=128", "collector.demo_noise=0.3", "agent.bc_weight=1.0")
    tr = Trainer(conf, run_dir=tmp_path)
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

    tr = Trainer(cfg("collector.demo_frames=64", "collector.demo_noise=0.3", "agent.bc_weight=1.0",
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
    tr2 = Trainer(cfg("agent.bc_weight=1.0", "collector.demo_label=true"), run_dir=tmp_path / "b")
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
    tr = Trainer(cfg(*over, "collector.total_frames=192"), run_dir=tmp_path / "plain")
    tr.run()
    data = tr.bc_replay[:]
    err = lambda t: (t.actor.module(*[data[k] for k in t.net.in_keys]) - data["demo_action"]).pow(2).sum(-1).mean().item()  # noqa: E731
    before = err(tr)
    tr2 = Trainer(cfg(*over, "agent.bc_pretrain_updates=300", "collector.total_frames=256"), run_dir=tmp_path / "pre")
    tr2.run()
    rec = [h for h in tr2.history if "bc_pretrain_loss" in h]
    assert len(rec) == 1 and rec[0]["frames"] == 192  # once, on the last demonstration batch
    assert "eval/success_rate" in rec[0]  # evaluated there although every_frames is 1000
    assert [h["frames"] for h in tr2.history if "eval/success_rate" in h] == [192, 256]  # then only at the end
    after = err(tr2)  # (the policy's one batch moved it a little after the pretraining)
    assert after < 0.5 * before, (before, after)
    pre = Trainer(cfg(*over, "agent.bc_pretrain_updates=50", "collector.total_frames=192"), run_dir=tmp_path / "t")
    pre.run()
    tgt, own = target_actor_weights(pre.loss.state_dict()), pre.actor.module.state_dict()
    assert tgt and set(tgt) <= set(own)
    for k, v in tgt.items():  # the last batch's pretraining ended the run: the target actor is the actor
        torch.testing.assert_close(v, own[k])
    with pytest.raises(ConfigError, match="agent.bc_pretrain_updates"):
        Trainer(cfg(*over[:3], "agent.bc_pretrain_updates=10"), run_dir=tmp_path / "bad")
    with pytest.raises(ConfigError, match="agent.bc_pretrain_updates"):
        Trainer(cfg("collector.demo_label=true", "agent.bc_weight=1.0", "replay.bc_capacity=100",
                     "agent.bc_pretrain_updates=10"), run_dir=tmp_path / "bad2")


def test_total_frames_equal_to_demo_frames_ends_right_after_the_pretraining(tmp_path):
    """square_full_control's `collector.total_frames: ${collector.demo_frames}`: with demo_frames not a whole
    number of batches the run still takes every demonstration batch (rounded up), pretrains, evaluates and
    stops there, with no frame of the policy's own; the same run as total_frames set to that rounded-up count."""
    from mmtorchrl.agents.trainer import Trainer

    over = ("collector.demo_frames=160", "collector.demo_noise=0.1", "agent.bc_weight=1.0", "replay.bc_capacity=1000",
            "agent.bc_pretrain_updates=20", "train.eval.every_frames=1000", "collector.updates_per_batch=1")
    interp = Trainer(cfg(*over, "collector.total_frames=${collector.demo_frames}"), run_dir=tmp_path / "interp")
    assert interp.cfg.collector.total_frames == 160
    interp.run()
    literal = Trainer(cfg(*over, "collector.total_frames=192"), run_dir=tmp_path / "literal")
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
    tr = Trainer(cfg(*over), run_dir=tmp_path)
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
    tr2 = Trainer(cfg(*over, "collector.demo_label=true"), run_dir=tmp_path / "label")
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
    tr3 = Trainer(cfg(*over, "collector.demo_label=true", f"resume={last}"), run_dir=tmp_path / "r")
    assert len(tr3.bc_replay) == 256 and key(tr3.bc_replay[:]) == key(lab)
    with pytest.raises(ConfigError, match="replay.bc_capacity"):
        Trainer(cfg("replay.bc_capacity=1000"), run_dir=tmp_path / "bad")
    with pytest.raises(ConfigError, match="replay.bc_capacity"):
        Trainer(cfg(*over[:3], "replay.bc_capacity=-1"), run_dir=tmp_path / "bad2")


def test_behaviour_cloning_needs_demonstrations(tmp_path):
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.errors import ConfigError

    with pytest.raises(ConfigError, match="agent.bc_weight"):
        Trainer(cfg("agent.bc_weight=1.0"), run_dir=tmp_path)


def test_demonstrations_from_the_dp_controller(tmp_path, monkeypatch):
    """collector.demo_baseline=dp: the stored demo_action is the DP controller's clean action; an
    unknown kind, or dp in a map, is a one-line error."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.controllers.dp import DPPolicy, DPSettings
    from mmtorchrl.errors import ConfigError

    small = DPSettings(half_width=12.0, spacing=0.5, samples=8)  # a quick table: the wiring is tested here
    monkeypatch.setattr(DPSettings, "for_task", classmethod(lambda cls, task: small))

    conf = cfg("motor=rotor", "motor.R=5", "task=timed_arrival", "collector.demo_frames=128",
               "collector.demo_baseline=dp", "agent.bc_weight=1.0")
    tr = Trainer(conf, run_dir=tmp_path)
    tr.run()
    data = tr.replay[: len(tr.replay)]
    d = data[data["demo"].reshape(-1) & ~data["relabelled"].reshape(-1)]
    assert d.shape[0] > 0
    dp = DPPolicy(tr.env, BaselinePolicy(tr.env, "steer"))
    torch.testing.assert_close(d["demo_action"], dp(d.select("pose", "desired_goal", "time").clone())["action"])
    with pytest.raises(ConfigError, match="collector.demo_baseline"):
        Trainer(cfg("collector.demo_frames=64", "collector.demo_baseline=oracle", "agent.bc_weight=1.0"),
                run_dir=tmp_path / "b").run()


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
    conf = cfg("motor=translator", "task=localization", "collector.demo_frames=128", "collector.demo_baseline=dp",
               "agent.bc_weight=1.0", "collector.demo_dp.objective=stay", "collector.demo_dp.far=transport", *small)
    tr = Trainer(conf, run_dir=tmp_path / "a")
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
        Trainer(cfg("collector.demo_frames=64", "agent.bc_weight=1.0", "collector.demo_dp.far=transport"),
                run_dir=tmp_path / "b").run()
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match=r"collector.demo_dp: unknown \['grid'\]; allowed: half_width"):
        Trainer(cfg("collector.demo_frames=64", "collector.demo_baseline=dp", "agent.bc_weight=1.0",
                     "+collector.demo_dp.grid=1.0"), run_dir=tmp_path / "d").run()
    with pytest.raises(ConfigError, match="world='square_channel'"):
        Trainer(cfg("world=square_channel", "env.sensor_size=12", "collector.demo_frames=64",
                     "collector.demo_baseline=dp", "agent.bc_weight=1.0", "collector.demo_dp.far=transport"),
                run_dir=tmp_path / "c").run()
    for bad, msg in ((["collector.demo_dp.spacing=0"], "collector.demo_dp.spacing: must be a number > 0"),
                     (["collector.demo_dp.half_width=0.5", "collector.demo_dp.spacing=1.0"],
                      "collector.demo_dp.spacing: must be at most collector.demo_dp.half_width"),
                     (["+collector.demo_baseline_params.turn_gain=abc"],
                      "collector.demo_baseline_params.turn_gain: must be a number > 0")):
        with pytest.raises(ConfigError) as e:  # was a ZeroDivisionError / TypeError inside the demonstrator
            Trainer(cfg("collector.demo_frames=64", "collector.demo_baseline=dp", "agent.bc_weight=1.0", *bad),
                    run_dir=tmp_path / "e").run()
        assert str(e.value).startswith(msg) and "\n" not in str(e.value), str(e.value)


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
    tr = Trainer(cfg("world=square_channel", *base), run_dir=tmp_path / "a")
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
        Trainer(cfg("world=map", f"world.name={tmp_path / 'box.npy'}", *base), run_dir=tmp_path / "b").run()
    assert "\n" not in str(e.value)
