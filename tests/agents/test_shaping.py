"""agent.shaping: potential-based shaping of the critic's targets (mmtorchrl/agents/shaping.py)."""
import math

import pytest
import torch
from tensordict import TensorDict
from helpers import cfg

from mmtorchrl.agents.shaping import DistanceShaping, distance_potential, make_shaping
from mmtorchrl.envs import MotorEnv
from mmtorchrl.errors import ConfigError

GAMMA = 0.99


def _straight_run(brownian: bool, seed: int = 0):
    """Full-control motors at (0, 0, 0) driven straight at full speed towards targets 20.5a ahead
    (noise-free: arrival at the 10th step), transitions stacked over time: (T, N) tensordicts."""
    n = 4
    env = MotorEnv("full_control", world="free_space", task="navigation", num_envs=n, brownian=brownian,
                   max_steps=None, seed=seed)
    pose = torch.zeros(n, 3)
    goal = torch.tensor([[20.5, 0.0]]).expand(n, 2).clone()
    td = env.reset(TensorDict(pose=pose, desired_goal=goal, batch_size=[n]))
    steps = []
    for _ in range(10):
        td["action"] = torch.tensor([[0.0, 1.0]]).expand(n, 2).clone()  # (w', v') = (0, 1)
        out = env.step(td)
        steps.append(out.select("pose", "desired_goal", ("next", "pose"), ("next", "reward"),
                                ("next", "terminated")).clone())
        td = out["next"].clone()
    return env, torch.stack(steps)


def test_noise_free_straight_run_has_zero_shaped_reward_until_arrival():
    """Phi is the value of a straight full-speed run, so on one the shaped reward is 0 (to rounding)
    at every step but the arriving one, where it is 1 - Phi(s) = 1 - gamma**0.75 (2.5a to go, 0.75 steps to the 1a radius)."""
    env, traj = _straight_run(brownian=False)
    assert traj[-1]["next", "terminated"].all() and not traj[:-1]["next", "terminated"].any()
    shaping = DistanceShaping(GAMMA, env.params.step_length, env.task.threshold)
    shaped = shaping(traj.clone())["next", "reward"]
    assert shaped[:-1].abs().max() < 1e-5
    assert shaped[-1] == pytest.approx(torch.full_like(shaped[-1], 1 - GAMMA ** 0.75), abs=1e-5)


def test_shaped_return_telescopes_to_return_minus_start_potential():
    """With Brownian noise (a wandering path, arrival or not): sum_t gamma^t r'_t equals
    sum_t gamma^t r_t - Phi(s_0) + gamma^T Phi(s_T) (the last term 0 for an arrived motor)."""
    env, traj = _straight_run(brownian=True, seed=3)
    shaping = DistanceShaping(GAMMA, env.params.step_length, env.task.threshold)
    shaped = shaping(traj.clone())["next", "reward"][..., 0]
    r = traj["next", "reward"][..., 0]
    term = traj["next", "terminated"][..., 0]
    alive = torch.cat([torch.ones(1, r.shape[1], dtype=torch.bool), ~term[:-1]]).cumprod(0).bool()  # before arrival
    disc = GAMMA ** torch.arange(r.shape[0], dtype=torch.float32)[:, None]
    phi0 = shaping.potential(traj[0]["pose"], traj[0]["desired_goal"])[:, 0]
    last = shaping.potential(traj[-1]["next", "pose"], traj[-1]["desired_goal"])[:, 0]
    tail = GAMMA ** r.shape[0] * last * (~term.any(0)).float()
    lhs = (disc * shaped * alive).sum(0)
    rhs = (disc * r * alive).sum(0) - phi0 + tail
    assert torch.allclose(lhs, rhs, atol=1e-5)
    assert (r * alive).sum(0).max() <= 1  # one arrival reward at most


def test_shaping_sets_a_new_reward_tensor_by_the_formula():
    """The shaped reward of one hand-computed transition; the batch's old reward tensor is not written to
    (the stored replay rewards: test_training_with_shaping_runs_and_stores_the_env_reward)."""
    reward = torch.zeros(5, 1)
    td = TensorDict({"pose": torch.zeros(5, 3), "desired_goal": torch.full((5, 2), 10.0),
                     "next": {"pose": torch.ones(5, 3), "reward": reward, "terminated": torch.zeros(5, 1, dtype=torch.bool)}},
                    batch_size=[5])
    out = DistanceShaping(GAMMA, 2.0, 1.0)(td.clone(False))
    assert (reward == 0).all()  # a new tensor was set, the old one untouched
    d0, d1 = math.hypot(10, 10), math.hypot(9, 9)
    want = GAMMA * GAMMA ** ((d1 - 1) / 2) - GAMMA ** ((d0 - 1) / 2)
    assert out["next", "reward"] == pytest.approx(torch.full((5, 1), want), abs=1e-6)
    assert distance_potential(torch.zeros(1, 3), torch.tensor([[0.5, 0.0]]), GAMMA, 2.0, 1.0).item() == 1.0


def test_make_shaping_errors_name_the_field():
    env = MotorEnv("full_control", task="localization", num_envs=2)
    assert make_shaping(cfg(), env) is None  # the default: none
    with pytest.raises(ConfigError, match=r"agent.shaping: unknown 'dist'; allowed: none, distance"):
        make_shaping(cfg("agent.shaping=dist"), env)
    with pytest.raises(ConfigError, match=r"agent.shaping: .*task=localization; allowed here: none"):
        make_shaping(cfg("agent.shaping=distance"), env)


def test_training_with_shaping_runs_and_stores_the_env_reward(tmp_path):
    """A tiny run with agent.shaping=distance: the replay keeps SPEC's 0/1 rewards (only the sampled
    batch is shaped) and the loss inside `Trainer.update` receives the shaped rewards, r + gamma Phi(s') - Phi(s)."""
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(cfg("agent.shaping=distance", "train.logger.backend=none"), run_dir=tmp_path)
    s = tr.run()
    assert s["updates"] > 0
    stored = tr.replay.sample()["next", "reward"]
    assert ((stored == 0) | (stored == 1)).all()

    seen = []
    loss = tr.loss

    class Spy(torch.nn.Module):  # what the update hands the DDPG loss
        def __init__(self):
            super().__init__()
            self.inner = loss

        def forward(self, batch):
            seen.append(batch.clone())
            return self.inner(batch)

    tr.loss = Spy()
    tr.update()
    (batch,) = seen
    shaped = batch["next", "reward"]
    assert not ((shaped == 0) | (shaped == 1)).all()
    # undo the shaping with the same potential: SPEC's 0/1 reward comes back
    shaping = DistanceShaping(tr.cfg.agent.gamma, tr.env.params.step_length, tr.env.task.threshold)
    phi = shaping.potential(batch["pose"], batch["desired_goal"])
    phi_next = shaping.potential(batch["next", "pose"], batch["desired_goal"])
    alive = (~batch["next", "terminated"]).float()
    raw = shaped - float(tr.cfg.agent.gamma) * phi_next * alive + phi
    assert torch.allclose(raw, raw.round(), atol=1e-5) and ((raw.round() == 0) | (raw.round() == 1)).all()
