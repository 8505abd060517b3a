"""The channel transport DP (mmtorchrl.controllers.dp_channel): its ceiling against the free-space one in a
straight walled channel, the controller in the env, the node grid, and its errors."""
import math

import numpy as np
import pytest
import torch

from mmtorchrl import ConfigError
from mmtorchrl.controllers.dp import DPSettings, TransportDP
from mmtorchrl.controllers.dp_channel import ChannelDPPolicy, ChannelDPSettings, ChannelTransportDP
from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.rollout import rollout, start_state
from mmtorchrl.physics.maps import CONTACT


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """A straight periodic channel: walls in rows 0-1 and 10-11, nothing in between (period 8 px)."""
    grid = np.zeros((12, 8), dtype=np.uint8)
    grid[:2] = grid[-2:] = 1
    path = tmp_path_factory.mktemp("maps") / "straight.npy"
    np.save(path, grid)
    env = MotorEnv(motor="translator", world=str(path), periodic=True, num_envs=100, max_steps=None, seed=5)
    return env, ChannelTransportDP(env, ChannelDPSettings(spacing=1.0, headings=24, samples=16, v_levels=3))


@pytest.mark.slow
def test_straight_channel_ceiling_is_the_free_space_one(straight):
    """Walls parallel to the axis take away only the motion across it, which does not count: the best
    translator speed along a straight channel is the free-space transport ceiling (0.303 v_max,
    TransportDP). The table's gain (coarse grids: a little below) and its controller in the env
    (100 motors, 20 tau) both find it; neither beats the physical limit 1/pi."""
    env, dp = straight
    free = TransportDP(env.params, "translator", DPSettings(v_levels=3, samples=512)).ceiling
    assert free == pytest.approx(0.303, abs=0.004)
    assert free - 0.02 < dp.ceiling < 1 / math.pi
    # headings uniform: the translator's heading does not depend on its actions, so this is its
    # stationary distribution and the run has no start-up transient
    theta = (torch.rand(100, generator=torch.Generator().manual_seed(0)) * 2 - 1) * math.pi
    pose = torch.cat([torch.tensor([[5.5, 0.0]]).expand(100, 2), theta[:, None]], -1)
    td = start_state(env, pose, torch.tensor([5.5, 1000.0]))
    r = rollout(env, ChannelDPPolicy(dp), td, 200, record_every=None, progress=False)
    y = r["td"]["pose"][:, 1] / (20.0 * env.params.v_max)
    ci = 1.96 * float(y.std()) / 100 ** 0.5
    assert abs(float(y.mean()) - free) < max(ci, 0.02), (float(y.mean()), ci)
    assert (r["td"]["pose"][:, 0] >= 2.5).all() and (r["td"]["pose"][:, 0] <= 8.5).all()  # stayed in the lane


@pytest.mark.slow
def test_nodes_where_a_motor_does_not_fit_are_moved_where_it_does(straight):
    env, dp = straight
    assert dp.nodes.shape == (dp.nx * dp.ny * dp.K, 3) and (dp.nx, dp.ny, dp.K) == (12, 8, 24)
    assert (env.prepared_map.clearance_at(dp.nodes[:, :2]) >= CONTACT).all()
    # the antithetic draws: translational noise sums to zero over the sample
    assert torch.allclose(dp.noise.sum(0), torch.zeros(dp.noise.shape[1:]), atol=1e-5)


def test_errors():
    with pytest.raises(ConfigError, match="periodic map"):
        ChannelTransportDP(MotorEnv(motor="translator", world="square_channel", num_envs=1))
    with pytest.raises(ConfigError, match=r"channel dp.samples: must be even \(antithetic pairs\), got 3"):
        ChannelDPSettings(samples=3)
    with pytest.raises(ConfigError, match="channel dp.headings: must be an integer >= 4, got 0"):
        ChannelDPSettings(headings=0)  # one field named (the message listed spacing and samples too)
    assert type(ChannelDPSettings(headings=8.0).headings) is int


COARSE = ChannelDPSettings(spacing=1.0, headings=8, samples=2, v_levels=3, iters=300)


def test_channel_dp_baseline_hands_over_to_the_planner_near_and_behind_the_target():
    """baseline:dp in the finite square channel (ChannelHybridPolicy): the transport DP's action for
    targets more than `handover` ahead along +y, exactly the planner's for the others; one solve per
    process for the same motor, noise, world and settings."""
    from mmtorchrl.controllers.baselines import BaselinePolicy, make_baseline
    from mmtorchrl.controllers.dp_channel import ChannelHybridPolicy, solved_channel_dp

    env = MotorEnv(motor="translator", world="square_channel", num_envs=6, seed=1)
    hybrid = make_baseline(env, "dp", dp_settings=COARSE)
    assert isinstance(hybrid, ChannelHybridPolicy) and hybrid.meta["baseline"] == "channel_dp+planner+descent"
    assert solved_channel_dp(env, COARSE) is hybrid.dp  # cached, and solved on the periodic channel
    assert hybrid.dp.omap.periodic and hybrid.dp.P == 32.0
    pose = torch.tensor([[14.0, 30.0, 0.3]]).expand(6, 3).clone()
    pose[:, 2] = torch.linspace(-3.0, 3.0, 6)
    goal = torch.tensor([[14.0, 100.0], [14.0, 100.0], [14.0, 100.0],  # far ahead: DP
                         [14.0, 35.0], [14.0, 5.0], [4.0, 30.0]])      # near, behind, across: planner
    td = start_state(env, pose, goal)
    act = hybrid(td.clone())["action"]
    planner = BaselinePolicy(env, "planner")(td.clone())["action"]
    dp = ChannelDPPolicy(hybrid.dp)(td.clone())["action"]
    assert torch.equal(act[:3], dp[:3]) and torch.equal(act[3:], planner[3:])
    assert not torch.equal(act[:3], planner[:3])  # the two controllers do differ there


def test_channel_dp_baseline_errors(tmp_path):
    from mmtorchrl.controllers.baselines import make_baseline

    env = MotorEnv(motor="translator", world="square_channel", num_envs=1)
    with pytest.raises(ConfigError, match="do not apply in a channel"):
        make_baseline(env, "dp", dp_settings=DPSettings())
    grid = np.zeros((12, 8), dtype=np.uint8)
    grid[:2] = grid[-2:] = 1
    np.save(tmp_path / "m.npy", grid)
    with pytest.raises(ConfigError, match="has no periodic version") as e:
        make_baseline(MotorEnv(motor="translator", world=str(tmp_path / "m.npy"), num_envs=1), "dp")
    assert "\n" not in str(e.value)
