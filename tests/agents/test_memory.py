"""Recurrent networks (agent.memory=gru): the GRU actor and critic, the collector carrying the actor's
state, the replayed windows (SequenceRelabeller), the masked recurrent TD3 loss, training, checkpoints
and loaded policies."""
import importlib.util

import pytest
import torch
from helpers import ROOT, cfg
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from torchrl.modules import set_recurrent_mode

import mmtorchrl
from mmtorchrl import ConfigError
from mmtorchrl.agents import (
    NetConfig,
    RecurrentPolicy,
    SequenceRelabeller,
    make_train_env,
    recurrent_network,
    with_step_init,
)
from mmtorchrl.agents.checkpoint import export_policy, load_checkpoint
from mmtorchrl.agents.factories import add_memory_primer, make_loss, make_replay_buffer, replay_items
from mmtorchrl.agents.trainer import Trainer, train
from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.rollout import rollout


def _load_benchmark(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


NET = dict(motor="full_control", encoder="cnn_small", memory="gru", memory_units=16, mlp_hidden=[32, 32])


def _obs(*shape, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"target": torch.randn(*shape, 2, generator=g) * 10,
            "sensor": (torch.rand(*shape, 1, 30, 30, generator=g) > 0.8).to(torch.uint8)}


def test_recurrent_actor_sequence_pass_equals_step_by_step():
    torch.manual_seed(0)
    actor = recurrent_network(NetConfig(**NET), "actor")
    B, W = 3, 7
    init = torch.zeros(B, W, 1, dtype=torch.bool)
    init[:, 0] = True
    td = TensorDict({**_obs(B, W), "is_init": init}, batch_size=[B, W])
    with torch.no_grad():
        with set_recurrent_mode(True):
            seq = actor(td.clone())["action"]
        x, steps = None, []
        for t in range(W):
            cur = td[:, t].clone()
            if x is not None:
                cur.set("actor_rs", x.get("actor_rs"))
            out = actor(cur)
            steps.append(out["action"])
            x = step_mdp(out)
    torch.testing.assert_close(torch.stack(steps, 1), seq, atol=1e-5, rtol=0)
    # the state is used: the same observation after other histories gives other actions
    assert (seq[:, 1:] - actor(td[:, 1:].clone().set("is_init", torch.ones(B, W - 1, 1, dtype=torch.bool)))["action"]
            ).abs().max() > 1e-4
    # is_init zeroes the state: a step with is_init acts as the first step, whatever came before
    with torch.no_grad():
        first = actor(td[:, 0].clone())["action"]
        later = td[:, 0].clone().set("actor_rs", x.get("actor_rs"))
        torch.testing.assert_close(actor(later)["action"], first)


def test_net_config_refuses_unknown_memory_mirror_and_the_paper_conv_net():
    for bad, field in ((dict(memory="lstm"), "agent.memory"), (dict(mirror=True), "agent.memory"),
                       (dict(encoder="cnn"), "agent.encoder"), (dict(memory_units=0), "agent.memory_units")):
        with pytest.raises(ConfigError, match=field) as e:
            NetConfig(**{**NET, **bad})
        assert "\n" not in str(e.value) and "allowed" in str(e.value)


def test_collector_carries_the_actors_state_through_steps_resets_and_batches():
    env = MotorEnv("full_control", world="square_channel", num_envs=4, max_steps=5, seed=0)
    tenv = make_train_env(env)
    actor = recurrent_network(NetConfig(**{**NET, "sensor_size": env.sensor_size}), "actor")
    add_memory_primer(tenv, actor)
    col = Collector(tenv, actor, frames_per_batch=4 * 6, total_frames=4 * 12, split_trajs=False,
                    auto_register_policy_transforms=False)
    batches = [b.clone() for b in col]
    col.shutdown()
    b = torch.cat(batches, 1)  # [4, 12]: episodes of 5 steps span the two batches
    rs, nxt = b.get("actor_rs"), b.get(("next", "actor_rs"))
    init = b.get("is_init").squeeze(-1)
    assert init[:, 0].all() and init[:, 5].all() and init[:, 10].all() and not init[:, 1:5].any()
    assert (rs[init] == 0).all()  # zero at every episode's first step
    carried = ~init[:, 1:]
    torch.testing.assert_close(rs[:, 1:][carried], nxt[:, :-1][carried])  # the previous step's output
    assert rs[~init].abs().amax() > 0  # and the state really flows back (not silently zero)
    # the collected actions are what one sequence pass of the episode gives
    with torch.no_grad(), set_recurrent_mode(True), set_exploration_type(ExplorationType.DETERMINISTIC):
        ep = b[:, :5].select("target", "sensor", "is_init").clone()
        torch.testing.assert_close(actor(ep)["action"], b[:, :5].get("action"), atol=1e-5, rtol=0)


def _windows(seq_len=4, burn_in=3, her_ratio=0.0, strategy="future", max_steps=9):
    env = MotorEnv("full_control", num_envs=3, max_steps=max_steps, seed=1, max_target_distance=3.0)
    tenv = make_train_env(env)
    from torchrl.envs.utils import RandomPolicy

    torch.manual_seed(0)
    col = Collector(tenv, RandomPolicy(tenv.full_action_spec), frames_per_batch=3 * 7, total_frames=3 * 7 * 5,
                    split_trajs=False)
    batches = [b.clone() for b in col]
    col.shutdown()
    her = SequenceRelabeller(env.goal_outcome, seq_len=seq_len, burn_in=burn_in, her_ratio=her_ratio,
                             strategy=strategy, generator=torch.Generator().manual_seed(0))
    return env, batches, torch.cat([her(b) for b in batches], 0)


def test_windows_are_consecutive_steps_of_one_episode_and_learn_each_step_once():
    env, batches, out = _windows()
    assert out.ndim == 2 and out.shape[1] == 7
    steps = torch.cat([b.reshape(-1) for b in batches])
    traj, count = out.get(("collector", "traj_ids")), out.get("step_count").squeeze(-1)
    mask = out.get("loss_mask")
    valid_first = out.get("is_init").squeeze(-1)
    assert valid_first[:, 0].all() and not valid_first[:, 1:].any()
    assert out.get(("next", "is_init"))[:, 0].all()
    for w in range(out.shape[0]):
        m = mask[w]
        assert m.any() and m.sum() <= 4
        learn = torch.nonzero(m).squeeze(-1)
        # records up to the last learning step: one trajectory, consecutive steps
        upto = int(learn[-1]) + 1
        assert (traj[w, :upto] == traj[w, 0]).all()
        assert torch.equal(count[w, :upto], count[w, 0] + torch.arange(upto))
        # burn-in: 3 steps before the first learning step, or from the episode's first step
        assert int(learn[0]) == min(3, int(count[w, learn[0]]))
    # every step of every finished episode is learned on exactly once
    key = traj * 1000 + count
    learned = key[mask]
    assert learned.unique().numel() == learned.numel()
    done = steps.get(("next", "done")).squeeze(-1)
    finished = set(steps.get(("collector", "traj_ids"))[done].tolist())
    ids = steps.get(("collector", "traj_ids"))
    all_steps = {int(k) for k, t in zip(ids * 1000 + steps.get("step_count").squeeze(-1), ids) if int(t) in finished}
    assert set(learned.tolist()) == all_steps


@pytest.mark.parametrize("strategy", ["future", "final"])
def test_relabelled_windows_have_one_goal_from_the_episodes_future_and_stop_learning_at_arrival(strategy):
    env, batches, out = _windows(her_ratio=0.8, strategy=strategy)
    rel = out.get("relabelled")[:, 0, 0]
    assert rel.any() and (~rel).any()
    assert abs(rel.float().mean().item() - 0.8) < 0.05
    h = out[rel]
    goal = h.get("desired_goal")
    assert (goal == goal[:, :1]).all()  # one goal per window
    steps = torch.cat([b.reshape(-1) for b in batches])
    for w in range(h.shape[0]):
        m = h.get("loss_mask")[w]
        assert m.any()
        tid = h.get(("collector", "traj_ids"))[w, 0]
        first = h.get("step_count")[w][m].min()
        same = (steps.get(("collector", "traj_ids")) == tid) & (steps.get("step_count").squeeze(-1) >= first)
        assert (steps.get(("next", "achieved_goal"))[same] == goal[w, 0]).all(-1).any()
    reward, terminated, target = env.goal_outcome(h.get(("next", "pose")), goal, h.get(("next", "time")))
    assert torch.equal(h.get(("next", "reward")), reward) and torch.equal(h.get(("next", "terminated")), terminated)
    torch.testing.assert_close(h.get(("next", "target")), target)
    # nothing is learned after the first arrival at the relabelled goal
    learning = h.get("loss_mask").cummax(-1).values  # from the first learning step on
    term = terminated.squeeze(-1) & learning
    after = (term.cumsum(-1) - term.long()) > 0
    assert not (h.get("loss_mask") & after).any()
    assert (h.get("loss_mask") & term).any()  # arrivals are learned on


def test_masked_steps_do_not_move_the_loss():
    torch.manual_seed(0)
    net = NetConfig(**NET)
    actor, critic = recurrent_network(net, "actor"), recurrent_network(net, "critic")
    from omegaconf import OmegaConf

    conf = OmegaConf.create({"agent": {"loss": "td3", "loss_function": "smooth_l1", "gamma": 0.99, "tau": 0.01,
                                       "memory": "gru", "td3": {"policy_noise": 0.2, "noise_clip": 0.5}}})
    from torchrl.data import Bounded

    spec = Bounded(low=torch.tensor([-1.0, 0.0]), high=torch.tensor([1.0, 1.0]), shape=(2,))
    loss, _ = make_loss(conf, actor, critic, spec)
    B, W = 4, 6
    init = torch.zeros(B, W, 1, dtype=torch.bool)
    init[:, 0] = True
    mask = torch.zeros(B, W, dtype=torch.bool)
    mask[:, 2:5] = True
    zeros = torch.zeros(B, W, 1, dtype=torch.bool)
    td = TensorDict({**_obs(B, W), "is_init": init, "action": torch.rand(B, W, 2), "loss_mask": mask,
                     "next": TensorDict({**_obs(B, W, seed=1), "is_init": init.clone(), "reward": torch.rand(B, W, 1),
                                         "done": zeros, "terminated": zeros.clone()}, batch_size=[B, W])},
                    batch_size=[B, W])

    def value_loss(x):
        torch.manual_seed(1)  # the same target smoothing noise
        return loss(x.clone())["loss_qvalue"].item()

    ref = value_loss(td)
    later = td.clone()
    later.get("next").get("reward")[:, 5] += 10.0  # after the learning steps: masked
    assert value_loss(later) == pytest.approx(ref, abs=1e-6)
    inside = td.clone()
    inside.get("next").get("reward")[:, 3] += 10.0
    assert abs(value_loss(inside) - ref) > 1e-3


def test_replay_and_bc_buffers_count_capacity_and_batch_in_learning_steps():
    """With memory the replay (and BC's own buffer, by the same replay_items) holds windows of replay.seq_len
    steps: capacity / seq_len of them, agent.batch_size / seq_len per sample; without, single transitions."""
    c = cfg("agent.memory=gru", "replay.seq_len=4", "agent.batch_size=16", "replay.capacity=1000")
    assert replay_items(c, 1000, memory=True) == (250, 4)
    assert replay_items(c, 1000, memory=False) == (1000, 16)
    assert replay_items(c, 2, memory=True) == (1, 4)  # never an empty storage
    rb = make_replay_buffer(c, memory=True)
    assert rb.storage.max_size == 250 and rb.batch_size == 4


@pytest.mark.slow  # builds three trainers
def test_memory_config_errors_are_one_line(tmp_path):
    base = ["experiment=maps_full_control", "imitation=none", "world.family=maze", "world.maps=2", "world.height=30",
            "world.width=40", "agent.memory=gru", "agent.mlp_hidden=[32,32]"]
    for extra, field in ((["agent.loss=ddpg"], "agent.loss"), (["agent.batch_size=20"], "agent.batch_size"),
                         (["agent.memory=lstm"], "agent.memory")):
        with pytest.raises(ConfigError, match=field) as e:
            Trainer(cfg(*base, *extra), run_dir=tmp_path / field)
        assert "\n" not in str(e.value)


@pytest.mark.slow
def test_tiny_recurrent_run_trains_checkpoints_resumes_and_loads_as_a_policy(tmp_path):
    ov = ["experiment=maps_full_control", "imitation=none", "world.family=maze", "world.maps=2", "world.height=30",
          "world.width=40", "agent.memory=gru", "agent.memory_units=16", "agent.mlp_hidden=[32,32]",
          "replay.seq_len=4", "replay.burn_in=4", "agent.preact_l2=1e-4", "env.max_steps=12",
          "collector.total_frames=256", "agent.batch_size=16", "train.logger.backend=none"]
    s = train(cfg(*ov), run_dir=tmp_path / "run")
    assert s["updates"] > 0
    rec = [h for h in s["history"] if "critic_loss" in h][-1]
    assert all(rec[k] == rec[k] for k in ("actor_loss", "critic_loss", "td_error", "q_mean"))
    ck = tmp_path / "run" / "checkpoints" / "last.pt"
    assert load_checkpoint(ck)["net"]["memory"] == "gru"
    # resume continues; a feed-forward config is refused in one line
    more = train(cfg(*ov, "collector.total_frames=384", f"resume={ck}"), run_dir=tmp_path / "run")
    assert more["frames"] == 384
    # benchmarks/memory_probe.py rebuilds the run's evaluation set: as trained it gives best.pt's own evaluation
    probe = _load_benchmark("memory_probe").main([str(tmp_path / "run")])
    assert probe["memory"]["success_rate"] == more["best_eval_success"]
    assert 0.0 <= probe["wiped"]["success_rate"] <= 1.0
    with pytest.raises(ConfigError, match="agent.memory") as e:
        Trainer(cfg(*ov[:-1], "agent.memory=none", f"resume={ck}"), run_dir=tmp_path / "run")
    assert "\n" not in str(e.value)
    # the policy: the training actor stepped through a MotorEnv, its state carried by rollout()
    policy = mmtorchrl.load_policy(ck)
    assert isinstance(policy, RecurrentPolicy)
    tr = Trainer(cfg(*ov, f"resume={ck}"), run_dir=tmp_path / "run")
    env = MotorEnv("full_control", world="square_channel", num_envs=3, seed=0, max_steps=20)
    ref_env = MotorEnv("full_control", world="square_channel", num_envs=3, seed=0, max_steps=20)
    got = rollout(env, policy, env.reset(), 8, record_every=1, progress=False)
    want = rollout(ref_env, with_step_init(tr.actor), ref_env.reset(), 8, record_every=1, progress=False)
    torch.testing.assert_close(got["td"].get("pose"), want["td"].get("pose"))
    wiped = MotorEnv("full_control", world="square_channel", num_envs=3, seed=0, max_steps=20)
    td = wiped.reset()
    for _ in range(8):  # the state wiped at every step: another path, so the memory is used
        td = step_mdp(wiped.step(policy(td.exclude("actor_rs"))), keep_other=False)
    assert not torch.allclose(td.get("pose"), got["td"].get("pose"))
    # a recurrent actor has no mirror-symmetric form: export refuses before writing
    with pytest.raises(ConfigError, match="mirror") as e:
        export_policy(ck, tmp_path / "m.pt", mirror=True)
    assert "\n" not in str(e.value) and not (tmp_path / "m.pt").exists()
    export_policy(ck, tmp_path / "p.pt")
    again = mmtorchrl.load_policy(tmp_path / "p.pt")
    td0 = env.reset()
    torch.testing.assert_close(again(td0.clone())["action"], policy(td0.clone())["action"])
    # an update writes each sampled window's largest TD error over its learning steps as its priority
    sampler, n = tr.replay.sampler, len(tr.replay)
    assert n > 0 and tr.replay.storage[0].shape == (8,)  # windows of burn_in 4 + seq_len 4
    before = torch.as_tensor(sampler._sum_tree[torch.arange(n)]).clone()
    seen, sample = [], tr.replay.sample
    tr.replay.sample = lambda *a, **k: seen.append(sample(*a, **k)) or seen[-1]
    tr.update()
    (batch,) = seen
    idx = batch.get("index")[:, 0]
    assert batch.shape == (4, 8) and (batch.get("index") == idx[:, None]).all()  # 16 learning steps / seq_len 4
    td = (batch.get("td_error").detach() * batch.get("loss_mask")).amax(-1)
    after = torch.as_tensor(sampler._sum_tree[torch.arange(n)])
    once = [i for i in idx.unique().tolist() if int((idx == i).sum()) == 1]
    pos = torch.tensor([int((idx == i).nonzero()[0]) for i in once])
    torch.testing.assert_close(after[once], ((td[pos] + sampler._eps) ** sampler._alpha).to(after.dtype), rtol=1e-4,
                               atol=0)
    untouched = torch.ones(n, dtype=torch.bool)
    untouched[idx] = False
    assert untouched.any() and torch.equal(after[untouched], before[untouched])


@pytest.mark.slow
def test_a_recurrent_actor_clones_the_demonstrator_on_its_windows(tmp_path):
    """Imitation with agent.memory=gru: the demonstrator's and (imitation.label) the policy's own real windows
    go to BC's own buffer with their labels; BC runs each window as one sequence from a zero state (the actions
    the policy takes step by step in a rollout) over its labelled learning steps, and the pretraining on them
    pulls the GRU actor towards the demonstrator."""
    ov = ["experiment=maps_full_control", "world.family=maze", "world.maps=2", "world.height=30", "world.width=40",
          "agent.memory=gru", "agent.memory_units=16", "agent.mlp_hidden=[32,32]", "replay.seq_len=4",
          "replay.burn_in=4", "env.max_steps=12", "agent.batch_size=16", "train.logger.backend=none",
          "imitation.frames=192", "imitation.bc_capacity=4000", "train.eval.every_frames=100000",
          "collector.updates_per_batch=1"]
    plain = Trainer(cfg(*ov, "imitation.pretrain_updates=0", "collector.total_frames=192"), run_dir=tmp_path / "a")
    plain.run()
    windows = plain.imitation.buffer[:]
    assert windows.shape[0] > 0 and windows.ndim == 2 and windows.shape[1] == 8  # burn-in 4 + learning steps 4
    assert not bool(windows["relabelled"].any())  # real windows only: hindsight copies aim where no one demonstrated
    assert bool((windows["demo"][..., 0] & windows["loss_mask"]).any(-1).all())
    err = plain.imitation.bc_error(None)
    plain.imitation.buffer.sample = lambda: windows  # the whole buffer: BC's error, recomputed step by step below
    full = plain.imitation.bc_error(None)
    with torch.no_grad():
        x, steps = None, []
        for t in range(windows.shape[1]):
            cur = windows[:, t].select("target", "sensor", "is_init").clone()
            if x is not None:
                cur.set("actor_rs", x.get("actor_rs"))
            out = plain.actor(cur)
            steps.append(out["action"])
            x = step_mdp(out)
    mask = windows["demo"][..., 0] & windows["loss_mask"]
    want = (torch.stack(steps, 1) - windows["demo_action"]).pow(2).sum(-1)[mask].mean()
    torch.testing.assert_close(full.detach(), want, atol=1e-5, rtol=1e-4)
    assert err.requires_grad and float(err.detach()) > 0
    pre = Trainer(cfg(*ov, "imitation.pretrain_updates=300", "collector.total_frames=192"), run_dir=tmp_path / "b")
    pre.run()
    rec = [h for h in pre.history if "bc_pretrain_loss" in h]
    assert len(rec) == 1
    pre.imitation.buffer.sample = lambda: windows  # the same windows: the pretrained actor's error on them
    assert float(pre.imitation.bc_error(None).detach()) < 0.5 * float(full.detach()), (float(full.detach()), rec)
    # with imitation.label the policy's own windows carry labels too; BC's term enters the actor loss
    own = Trainer(cfg(*ov, "imitation.frames=64", "imitation.label=true", "imitation.pretrain_updates=0",
                      "collector.total_frames=256"), run_dir=tmp_path / "c")
    own.run()
    assert any("bc_loss" in h for h in own.history)
    data = own.replay[: len(own.replay)]
    learn = data["loss_mask"] & ~data["relabelled"][..., 0]
    assert bool(data["demo"][..., 0][learn].all())  # every real learning step labelled, the policy's as well
    assert len(own.imitation.buffer) > len(plain.imitation.buffer)  # 256 labelled frames against 192
