"""Imitation: demonstrations by a classical controller, demonstrator labels of the policy's own states,
behaviour cloning (from the replay batch or its own buffer) and behaviour-cloning pretraining."""
import pytest
import torch
from helpers import ROOT, cfg

from mmtorchrl.agents.checkpoint import load_checkpoint


@pytest.mark.slow
def test_demonstrations_fill_replay_with_the_planners_actions(tmp_path):
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import make_baseline

    conf = cfg("world=square_channel", "agent.encoder=cnn_small", "env.sensor_size=12",
               "imitation.frames=128", "imitation.noise=0.3", "imitation.bc_weight=1.0")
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
    bc = tr.imitation.bc_error(data)
    a = tr.actor.module(*[d[k] for k in tr.net.in_keys])
    torch.testing.assert_close(bc, (a - d["demo_action"]).pow(2).sum(-1).mean())


@pytest.mark.slow
def test_demo_label_labels_the_policys_own_frames(tmp_path):
    """imitation.label=true (DAgger-style): after the demonstrations the policy acts, and every one of
    its stored (unrelabelled) transitions carries the demonstrator's clean action for that state, so
    behaviour cloning covers them; without demonstration frames it labels from the first frame."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import make_baseline

    tr = Trainer(cfg("imitation.frames=64", "imitation.noise=0.3", "imitation.bc_weight=1.0",
                      "imitation.label=true"), run_dir=tmp_path)
    tr.run()
    assert [h["demo"] for h in tr.history] == [1.0, 0.0, 0.0, 0.0]  # 64 demonstrator frames, then the policy
    data = tr.replay[: len(tr.replay)]
    own = data[~data["relabelled"].reshape(-1)]
    assert bool(own["demo"].all())  # labelled, demonstrator's and policy's frames alike
    clean = make_baseline(tr.env)(own.select("pose", "desired_goal").clone())["action"]
    torch.testing.assert_close(own["demo_action"], clean)
    # the policy's frames act with the actor (+ its OU noise), not the demonstrator: actions differ from labels
    assert not torch.allclose(own["action"], own["demo_action"])
    tr2 = Trainer(cfg("imitation.bc_weight=1.0", "imitation.label=true"), run_dir=tmp_path / "b")
    tr2.run()
    assert any("bc_loss" in h for h in tr2.history)


@pytest.mark.slow
def test_bc_pretrain_clones_the_demonstrator_then_evaluates(tmp_path):
    """imitation.pretrain_updates: after the last demonstration batch the actor takes that many pure BC
    steps on BC's buffer (its error to the demonstrator's actions falls well below the untrained actor's),
    the target actor is set to it, and that actor is evaluated at once (off the every_frames schedule);
    without the buffer or the demonstrations it is a one-line error."""
    from mmtorchrl.agents.checkpoint import target_actor_weights
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.errors import ConfigError

    over = ("imitation.frames=192", "imitation.noise=0.1", "imitation.bc_weight=1.0",
            "imitation.bc_capacity=1000", "train.eval.every_frames=1000", "collector.updates_per_batch=1")
    tr = Trainer(cfg(*over, "collector.total_frames=192"), run_dir=tmp_path / "plain")
    tr.run()
    data = tr.imitation.buffer[:]
    err = lambda t: (t.actor.module(*[data[k] for k in t.net.in_keys]) - data["demo_action"]).pow(2).sum(-1).mean().item()  # noqa: E731
    before = err(tr)
    tr2 = Trainer(cfg(*over, "imitation.pretrain_updates=300", "collector.total_frames=256"), run_dir=tmp_path / "pre")
    tr2.run()
    rec = [h for h in tr2.history if "bc_pretrain_loss" in h]
    assert len(rec) == 1 and rec[0]["frames"] == 192  # once, on the last demonstration batch
    assert "eval/success_rate" in rec[0]  # evaluated there although every_frames is 1000
    assert [h["frames"] for h in tr2.history if "eval/success_rate" in h] == [192, 256]  # then only at the end
    after = err(tr2)  # (the policy's one batch moved it a little after the pretraining)
    assert after < 0.5 * before, (before, after)
    pre = Trainer(cfg(*over, "imitation.pretrain_updates=50", "collector.total_frames=192"), run_dir=tmp_path / "t")
    pre.run()
    tgt, own = target_actor_weights(pre.loss.state_dict()), pre.actor.module.state_dict()
    assert tgt and set(tgt) <= set(own)
    for k, v in tgt.items():  # the last batch's pretraining ended the run: the target actor is the actor
        torch.testing.assert_close(v, own[k])
    with pytest.raises(ConfigError, match="imitation.pretrain_updates"):
        Trainer(cfg(*over[:3], "imitation.pretrain_updates=10"), run_dir=tmp_path / "bad")
    with pytest.raises(ConfigError, match="imitation.pretrain_updates"):
        Trainer(cfg("imitation.label=true", "imitation.bc_weight=1.0", "imitation.bc_capacity=100",
                     "imitation.pretrain_updates=10"), run_dir=tmp_path / "bad2")


@pytest.mark.slow
def test_total_frames_equal_to_demo_frames_ends_right_after_the_pretraining(tmp_path):
    """square_full_control's `collector.total_frames: ${imitation.frames}`: with imitation.frames not a whole
    number of batches the run still takes every demonstration batch (rounded up), pretrains, evaluates and
    stops there, with no frame of the policy's own; the same run as total_frames set to that rounded-up count."""
    from mmtorchrl.agents.trainer import Trainer

    over = ("imitation.frames=160", "imitation.noise=0.1", "imitation.bc_weight=1.0", "imitation.bc_capacity=1000",
            "imitation.pretrain_updates=20", "train.eval.every_frames=1000", "collector.updates_per_batch=1")
    interp = Trainer(cfg(*over, "collector.total_frames=${imitation.frames}"), run_dir=tmp_path / "interp")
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


@pytest.mark.slow
def test_bc_buffer_holds_the_labelled_real_transitions(tmp_path):
    """imitation.bc_capacity > 0: behaviour cloning samples its own uniform batch from a buffer of exactly the
    labelled real transitions (demonstrations, then with imitation.label the policy's own states; no hindsight
    copies), each with the demonstrator's clean action; last.pt carries it and a resume restores it; without
    imitation.bc_weight the buffer is a one-line error."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import make_baseline
    from mmtorchrl.errors import ConfigError

    over = ("imitation.frames=64", "imitation.noise=0.3", "imitation.bc_weight=1.0", "imitation.bc_capacity=1000")
    tr = Trainer(cfg(*over), run_dir=tmp_path)
    tr.run()
    assert len(tr.imitation.buffer) == 64  # the demonstrator's frames only: the policy's frames carry no label
    own = tr.imitation.buffer[:]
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
    bc = tr.imitation.bc_error(data[:0])
    torch.manual_seed(3)
    b = tr.imitation.buffer.sample()
    assert b.shape[0] == int(tr.cfg.agent.batch_size)
    a = tr.actor.module(*[b[k] for k in tr.net.in_keys])
    torch.testing.assert_close(bc, (a - b["demo_action"]).pow(2).sum(-1).mean())
    # with imitation.label the policy's own states are labelled too: every real frame lands in it
    tr2 = Trainer(cfg(*over, "imitation.label=true"), run_dir=tmp_path / "label")
    tr2.run()
    assert len(tr2.imitation.buffer) == 256
    lab = tr2.imitation.buffer[:]
    pose_free = make_baseline(tr2.env)  # labels are the planner's clean actions: check on the replay's copies
    d = tr2.replay[: len(tr2.replay)]
    d = d[~d["relabelled"].reshape(-1)]
    torch.testing.assert_close(d["demo_action"], pose_free(d.select("pose", "desired_goal").clone())["action"])
    assert len(d) and key(d) <= key(lab)
    # resume: last.pt holds the buffer and a resumed trainer starts from it
    last = tmp_path / "label" / "checkpoints" / "last.pt"
    assert "bc_replay" in load_checkpoint(last)
    tr3 = Trainer(cfg(*over, "imitation.label=true", f"resume={last}"), run_dir=tmp_path / "r")
    assert len(tr3.imitation.buffer) == 256 and key(tr3.imitation.buffer[:]) == key(lab)
    with pytest.raises(ConfigError, match="imitation.bc_capacity"):
        Trainer(cfg("imitation.bc_capacity=1000"), run_dir=tmp_path / "bad")
    with pytest.raises(ConfigError, match="imitation.bc_capacity"):
        Trainer(cfg(*over[:3], "imitation.bc_capacity=-1"), run_dir=tmp_path / "bad2")


def test_behaviour_cloning_needs_demonstrations(tmp_path):
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.errors import ConfigError

    with pytest.raises(ConfigError, match="imitation.bc_weight"):
        Trainer(cfg("imitation.bc_weight=1.0"), run_dir=tmp_path)


@pytest.mark.slow
def test_demonstrations_from_the_dp_controller(tmp_path, monkeypatch):
    """imitation.demonstrator=dp: the stored demo_action is the DP controller's clean action; an
    unknown kind, or dp in a map, is a one-line error."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.controllers.dp import DPPolicy, DPSettings
    from mmtorchrl.errors import ConfigError

    small = DPSettings(half_width=12.0, spacing=0.5, samples=8)  # a quick table: the wiring is tested here
    monkeypatch.setattr(DPSettings, "for_task", classmethod(lambda cls, task: small))

    conf = cfg("motor=rotor", "motor.R=5", "task=timed_arrival", "imitation.frames=128",
               "imitation.demonstrator=dp", "imitation.bc_weight=1.0")
    tr = Trainer(conf, run_dir=tmp_path)
    tr.run()
    data = tr.replay[: len(tr.replay)]
    d = data[data["demo"].reshape(-1) & ~data["relabelled"].reshape(-1)]
    assert d.shape[0] > 0
    dp = DPPolicy(tr.env, BaselinePolicy(tr.env, "steer"))
    torch.testing.assert_close(d["demo_action"], dp(d.select("pose", "desired_goal", "time").clone())["action"])
    with pytest.raises(ConfigError, match="imitation.demonstrator"):
        Trainer(cfg("imitation.frames=64", "imitation.demonstrator=oracle", "imitation.bc_weight=1.0"),
                run_dir=tmp_path / "b").run()


@pytest.mark.slow
def test_demonstrations_from_the_dp_controller_with_its_own_table(tmp_path, monkeypatch):
    """imitation.dp: the free-space dp demonstrator's table (DPSettings fields; null = the task's
    default), e.g. objective stay with the transport controller off the grid; the stored demo_action
    is that controller's clean action. Set with another demonstrator or in a channel, it is a one-line
    error."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.controllers.dp import DPPolicy, DPSettings, TransportDPPolicy
    from mmtorchrl.errors import ConfigError

    small = ("imitation.dp.half_width=6.0", "imitation.dp.spacing=1.0", "imitation.dp.samples=4",
             "imitation.dp.horizon=1.0")  # a quick table: the wiring is tested here
    conf = cfg("motor=translator", "task=localization", "imitation.frames=128", "imitation.demonstrator=dp",
               "imitation.bc_weight=1.0", "imitation.dp.objective=stay", "imitation.dp.far=transport", *small)
    tr = Trainer(conf, run_dir=tmp_path / "a")
    demo = tr.imitation.demonstrator().baseline
    assert demo.table.stay and demo.table.s.spacing == 1.0 and isinstance(demo.fallback, TransportDPPolicy)
    tr.run()
    data = tr.replay[: len(tr.replay)]
    d = data[data["demo"].reshape(-1) & ~data["relabelled"].reshape(-1)]
    assert d.shape[0] > 0
    s = DPSettings.resolve("localization", tr.env.params, objective="stay", far="transport", half_width=6.0,
                           spacing=1.0, samples=4, horizon=1.0)
    dp = DPPolicy(tr.env, BaselinePolicy(tr.env, "steer"), s)
    torch.testing.assert_close(d["demo_action"], dp(d.select("pose", "desired_goal").clone())["action"])
    with pytest.raises(ConfigError, match="imitation.dp: the free-space DP's table") as e:
        Trainer(cfg("imitation.frames=64", "imitation.bc_weight=1.0", "imitation.dp.far=transport"),
                run_dir=tmp_path / "b").run()
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match=r"imitation.dp: unknown \['grid'\]; allowed: half_width"):
        Trainer(cfg("imitation.frames=64", "imitation.demonstrator=dp", "imitation.bc_weight=1.0",
                     "+imitation.dp.grid=1.0"), run_dir=tmp_path / "d").run()
    with pytest.raises(ConfigError, match="world='square_channel'"):
        Trainer(cfg("world=square_channel", "env.sensor_size=12", "imitation.frames=64",
                     "imitation.demonstrator=dp", "imitation.bc_weight=1.0", "imitation.dp.far=transport"),
                run_dir=tmp_path / "c").run()
    for bad, msg in ((["imitation.dp.spacing=0"], "imitation.dp.spacing: must be a number > 0"),
                     (["imitation.dp.half_width=0.5", "imitation.dp.spacing=1.0"],
                      "imitation.dp.spacing: must be at most imitation.dp.half_width"),
                     (["+imitation.demonstrator_params.turn_gain=abc"],
                      "imitation.demonstrator_params.turn_gain: must be a number > 0")):
        with pytest.raises(ConfigError) as e:  # not a ZeroDivisionError / TypeError inside the demonstrator
            Trainer(cfg("imitation.frames=64", "imitation.demonstrator=dp", "imitation.bc_weight=1.0", *bad),
                    run_dir=tmp_path / "e").run()
        assert str(e.value).startswith(msg) and "\n" not in str(e.value), str(e.value)


@pytest.mark.slow
def test_demonstrations_from_the_channel_dp(tmp_path, monkeypatch):
    """imitation.demonstrator=dp in the square channel: the demonstrator is ChannelHybridPolicy (the
    channel transport DP far ahead, the planner near); the stored demo_action is its clean action. In
    a map without a periodic version it is a one-line error."""
    import numpy as np

    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.controllers.dp_channel import ChannelDPSettings, ChannelHybridPolicy
    from mmtorchrl.errors import ConfigError

    small = ChannelDPSettings(spacing=1.0, headings=8, samples=2, v_levels=3, iters=300)  # the wiring only
    monkeypatch.setattr(ChannelHybridPolicy, "default_settings", small)
    base = ("motor=translator", "env.sensor_size=12", "agent.encoder=cnn_small", "imitation.frames=256",
            "imitation.demonstrator=dp", "imitation.bc_weight=1.0")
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


# where the training config stored in a shipped policy file (its "config" field) holds each imitation.* setting
SHIPPED_KEYS = {"frames": "collector.demo_frames", "demonstrator": "collector.demo_baseline",
                "demonstrator_params": "collector.demo_baseline_params", "dp": "collector.demo_dp",
                "noise": "collector.demo_noise", "label": "collector.demo_label", "bc_weight": "agent.bc_weight",
                "pretrain_updates": "agent.bc_pretrain_updates", "bc_capacity": "replay.bc_capacity"}


@pytest.mark.slow
def test_every_recipe_imitates_as_its_shipped_policy_was_trained():
    """`python train.py experiment=<name>` retrains the shipped policy: every imitation setting that its
    file records is the recipe's imitation.* value (a setting a file does not record is off there:
    the recipe's is too), and so is the training length. Without experiment= imitation is off."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    import mmtorchrl
    from mmtorchrl.agents.checkpoint import PRETRAINED_DIR
    from mmtorchrl.agents.imitation import make_imitation

    assert make_imitation(cfg(), None, None) is None
    off = OmegaConf.to_container(cfg().imitation)
    names = mmtorchrl.list_pretrained()
    assert len(names) == 22
    with_demonstrations = 0
    for name in names:
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
            recipe = OmegaConf.to_container(compose("config", overrides=[f"experiment={name}"]), resolve=True)
        trained = load_checkpoint(PRETRAINED_DIR / f"{name}.pt")["config"]
        for key, where in SHIPPED_KEYS.items():
            section, field = where.split(".")
            # files of this layout record the imitation node itself; older ones the keys of SHIPPED_KEYS
            value = trained["imitation"].get(key) if "imitation" in trained else trained[section].get(field)
            if key == "dp" and value is not None:
                value = {**off["dp"], **value}
            want = off[key] if value is None else value
            assert recipe["imitation"][key] == want, (name, key, recipe["imitation"][key], want)
        with_demonstrations += recipe["imitation"]["frames"] > 0
        # the same number of collected batches (square_full_control's ${imitation.frames} ends within one)
        batches = [-(-c["collector"]["total_frames"] // c["collector"]["frames_per_batch"]) for c in (recipe, trained)]
        assert batches[0] == batches[1], (name, batches)
    assert with_demonstrations == 20  # all but free_translator and maps_translator
