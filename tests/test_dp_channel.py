"""The channel transport DP (mmtorchrl.eval.dp_channel): its ceiling against the free-space one in a
straight walled channel, the controller in the env, the node grid, and its errors."""
import math

import numpy as np
import pytest
import torch

from mmtorchrl import ConfigError
from mmtorchrl.envs import MotorEnv
from mmtorchrl.eval.dp import DPSettings, TransportDP
from mmtorchrl.eval.dp_channel import ChannelDPPolicy, ChannelDPSettings, ChannelTransportDP
from mmtorchrl.eval.protocols import rollout, start_state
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


def test_nodes_where_a_motor_does_not_fit_are_moved_where_it_does(straight):
    env, dp = straight
    assert dp.nodes.shape == (dp.nx * dp.ny * dp.K, 3) and (dp.nx, dp.ny, dp.K) == (12, 8, 24)
    assert (env.prepared_map.clearance_at(dp.nodes[:, :2]) >= CONTACT).all()
    # the antithetic draws: translational noise sums to zero over the sample
    assert torch.allclose(dp.noise.sum(0), torch.zeros(dp.noise.shape[1:]), atol=1e-5)


def test_errors():
    with pytest.raises(ConfigError, match="periodic map"):
        ChannelTransportDP(MotorEnv(motor="translator", world="square_channel", num_envs=1))
    with pytest.raises(ConfigError, match="even samples"):
        ChannelDPSettings(samples=3)
