"""Prioritized replay and hindsight relabelling on batched [N, T] collector output."""
import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, PrioritizedSampler, TensorDictPrioritizedReplayBuffer
from torchrl.envs.utils import RandomPolicy

from mmtorchrl import ConfigError
from mmtorchrl.agents import HindsightRelabeller, make_replay_buffer, make_train_env
from mmtorchrl.envs import MotorEnv
from mmtorchrl.physics.sensor import local_target


def test_prioritized_sampler_constructs():
    # torchrl's compiled segment trees must load (a broken torch/torchrl pair raises here)
    sampler = PrioritizedSampler(max_capacity=16, alpha=0.6, beta=0.4)
    assert sampler is not None
    conf = OmegaConf.create({"replay": {"capacity": 16, "prioritized": True, "alpha": 0.6, "beta": 0.4, "eps": 1e-6},
                            "agent": {"batch_size": 4}})
    assert isinstance(make_replay_buffer(conf), TensorDictPrioritizedReplayBuffer)


def _collect(task="navigation", n=4, T=10, batches=4, max_steps=7, seed=0):
    env = MotorEnv("full_control", task=task, num_envs=n, max_steps=max_steps, seed=seed, max_target_distance=4.0)
    tenv = make_train_env(env)
    torch.manual_seed(seed)
    col = Collector(tenv, RandomPolicy(tenv.full_action_spec), frames_per_batch=n * T, total_frames=n * T * batches,
                    split_trajs=False)
    out = [b.clone() for b in col]
    col.shutdown()
    return env, out


@pytest.mark.parametrize("strategy", ["future", "final"])
@pytest.mark.parametrize("task", ["navigation", "timed_arrival"])
def test_relabelled_transitions_are_recomputed_and_stay_in_their_episode(strategy, task):
    env, batches = _collect(task)
    her = HindsightRelabeller(env.goal_outcome, strategy=strategy, her_ratio=0.8, with_source=True,
                              generator=torch.Generator().manual_seed(0))
    outs = [her(b) for b in batches]
    out = torch.cat(outs, 0)
    allsteps = torch.cat([b.reshape(-1) for b in batches], 0)
    traj = allsteps.get(("collector", "traj_ids"))
    step = allsteps.get("step_count").squeeze(-1)
    ach = allsteps.get(("next", "achieved_goal"))
    rel = out.get("relabelled").squeeze(-1)
    assert rel.any() and (~rel).any()
    assert abs(rel.float().mean().item() - 0.8) < 0.05  # her_ratio 0.8 -> 4 copies per real transition
    h = out[rel]
    goal = h.get("desired_goal")
    # reward 1 exactly when the achieved goal (next position) lies within the threshold of the new goal
    d = (h.get(("next", "achieved_goal")) - goal).norm(dim=-1, keepdim=True)
    arrived = d < env.task.threshold
    r = h.get(("next", "reward"))
    if task == "navigation":
        assert torch.equal(r == 1, arrived) and torch.equal(r == 0, ~arrived)
    else:  # timed arrival: +-1 on arrival, 0 otherwise
        assert torch.equal(r != 0, arrived)
        on_time = h.get(("next", "time")) >= env.task.T_c - 1e-6
        assert torch.equal(r == 1, arrived & on_time)
    assert torch.equal(h.get(("next", "terminated")), arrived)
    assert bool((h.get(("next", "done")) >= h.get(("next", "terminated"))).all())
    # local-frame targets equal a fresh recomputation from the stored global poses
    torch.testing.assert_close(h.get("target"), local_target(h.get("pose"), goal, 30.0))
    torch.testing.assert_close(h.get(("next", "target")), local_target(h.get(("next", "pose")), goal, 30.0))
    assert torch.equal(h.get(("next", "desired_goal")), goal)
    # every new goal is a position reached by the same env in the same episode, at this step or later
    for i in range(h.shape[0]):
        tid = h.get(("collector", "traj_ids"))[i]
        s = h.get("step_count")[i, 0]
        same = (traj == tid) & (step >= s)
        hit = (ach[same] == goal[i]).all(-1)
        assert hit.any(), f"goal {goal[i].tolist()} of traj {int(tid)} step {int(s)} not reached later in it"
        if strategy == "final":
            last = ach[traj == tid][step[traj == tid].argmax()]
            assert torch.equal(last, goal[i])
    # real transitions: each step of every finished episode exactly once, goals untouched
    real = out[~rel]
    key = real.get(("collector", "traj_ids")) * 1000 + real.get("step_count").squeeze(-1)
    assert key.unique().numel() == key.numel()
    finished = allsteps.get(("next", "done")).squeeze(-1)
    n_finished = sum(int((traj == t).sum()) for t in traj[finished].unique())
    assert real.shape[0] == n_finished


def test_her_ratio_zero_and_bad_config():
    env, batches = _collect()
    her = HindsightRelabeller(env.goal_outcome, her_ratio=0.0)
    out = torch.cat([her(b) for b in batches], 0)
    assert not out.get("relabelled").any()
    with pytest.raises(ConfigError, match="her_strategy"):
        HindsightRelabeller(env.goal_outcome, strategy="episode")
    with pytest.raises(ConfigError, match="her_ratio"):
        HindsightRelabeller(env.goal_outcome, her_ratio=1.0)


def test_episodes_spanning_batches_are_held_until_they_end():
    env, batches = _collect(T=3, batches=6, max_steps=7)
    her = HindsightRelabeller(env.goal_outcome, her_ratio=0.5, with_source=True)
    emitted = 0
    for b in batches:
        out = her(b)
        if out.numel():
            # only finished episodes are emitted: each emitted episode contains its done step
            tids = out.get(("collector", "traj_ids"))
            for t in tids.unique():
                assert out[tids == t].get(("next", "done")).any()
                emitted += 1
    assert emitted > 0  # episodes of up to 7 steps over 3-step batches: some did end and come out
    assert her.carry is None or her.carry.shape[1] < 7


def _filled_buffer(capacity=64, n=100):
    rb = TensorDictPrioritizedReplayBuffer(alpha=0.7, beta=0.5, storage=LazyTensorStorage(capacity), batch_size=16)
    rb.extend(TensorDict(x=torch.arange(n, dtype=torch.float32)[:, None], batch_size=[n]))
    return rb


def test_priorities_move_after_update_and_full_buffer_samples():
    rb = _filled_buffer()  # more items than capacity: the buffer wrapped around
    assert len(rb) == 64
    batch = rb.sample()
    idx = batch.get("index")
    before = torch.as_tensor(rb.sampler._sum_tree[idx]).clone()
    batch.set("td_error", torch.linspace(5.0, 50.0, batch.shape[0]))
    rb.update_tensordict_priority(batch)
    after = torch.as_tensor(rb.sampler._sum_tree[idx])
    assert not torch.allclose(before, after)
    rb.extend(TensorDict(x=torch.zeros(4, 1), batch_size=[4]))
    assert rb.sample().shape[0] == 16


def test_higher_td_error_is_sampled_more_often():
    """alpha = 0.7: one item given 100x the others' TD error is drawn ~100**0.7 = 25x as often."""
    torch.manual_seed(0)
    rb = _filled_buffer(n=64)
    everyone = torch.arange(64)
    rb.update_priority(everyone, torch.ones(64))
    rb.update_priority(torch.tensor([5]), torch.tensor([100.0]))
    draws = torch.cat([rb.sample().get("index") for _ in range(250)])  # 4000 draws
    share = (draws == 5).float().mean().item()
    expected = 100 ** 0.7 / (63 + 100 ** 0.7)  # ~0.28 (uniform: 1/64 = 0.016)
    assert share == pytest.approx(expected, rel=0.15)


def test_trainer_update_writes_the_losss_td_error_as_priority(tmp_path):
    """`Trainer.update` feeds the loss's TD errors back: afterwards the sampled rows (relabelled ones
    included) hold (|td_error| + eps)^alpha in the sum tree, and no other row changed."""
    from helpers import cfg

    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(cfg("train.logger.backend=none"), run_dir=tmp_path)
    tr.run()
    sampler = tr.replay.sampler
    n = len(tr.replay)
    before = torch.as_tensor(sampler._sum_tree[torch.arange(n)]).clone()
    seen = []
    sample = tr.replay.sample
    tr.replay.sample = lambda *a, **k: seen.append(sample(*a, **k)) or seen[-1]
    tr.update()
    (batch,) = seen
    idx, td = batch.get("index"), batch.get("td_error").detach()
    after = torch.as_tensor(sampler._sum_tree[torch.arange(n)])
    once = [i for i in idx.unique().tolist() if int((idx == i).sum()) == 1]
    pos = torch.tensor([int((idx == i).nonzero()[0]) for i in once])
    expected = (td[pos].abs() + sampler._eps) ** sampler._alpha
    assert torch.allclose(after[once], expected.to(after.dtype), rtol=1e-4)
    untouched = torch.ones(n, dtype=torch.bool)
    untouched[idx] = False
    assert untouched.any() and torch.equal(after[untouched], before[untouched])
