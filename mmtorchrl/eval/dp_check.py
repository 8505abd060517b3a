"""What a dynamic-programming controller achieves in the env (fresh noise) beside what its table predicts."""
from __future__ import annotations

import math

import torch

from mmtorchrl.controllers.dp import DPSettings, TransportDP
from mmtorchrl.controllers.dp_channel import (
    CHANNEL_DP_WORLDS,
    ChannelDPPolicy,
    ChannelDPSettings,
    ChannelTransportDP,
)
from mmtorchrl.errors import ConfigError


def transport_check(motor: str, R, settings: DPSettings, runs: int = 100, duration: float = 50.0):
    """TransportDP's ceiling, and the transport its greedy controller achieves in the env over
    `duration` tau from (0,0,0) towards (1000, 0) (the Fig. 4b protocol)."""
    from mmtorchrl.envs import MotorEnv

    env = MotorEnv(motor=motor, R=R, num_envs=runs, max_steps=None, seed=12345)
    dp = TransportDP(env.params, motor, settings)
    td = env.reset()
    td["pose"] = torch.zeros(runs, 3)
    goal = torch.tensor([1000.0, 0.0])
    for _ in range(int(round(duration / env.params.t_c))):
        d = goal - td["pose"][:, :2]
        phi = td["pose"][:, 2] - torch.atan2(d[:, 1], d[:, 0])
        td["action"] = dp.action(phi).to(td["pose"].dtype)
        td = env.step(td)["next"]
    x = td["pose"][:, 0] / (duration * env.params.v_max)
    return dp, float(x.mean()), 1.96 * float(x.std()) / math.sqrt(runs)


def channel_transport_check(motor: str, R, world: str, settings: ChannelDPSettings, runs: int = 100,
                            duration: float = 50.0, seed: int = 0, progress: bool = False):
    """The DP's ceiling, and the transport its controller achieves on the Fig. 5e protocol: `runs`
    motors from (14, 5, 0) in the periodic channel for `duration` tau, env seed as `evaluate.py`'s
    (seed + 30 for the square channel, + 31 for the cross channel)."""
    from mmtorchrl.envs import MotorEnv
    from mmtorchrl.envs.rollout import rollout, start_state, steps_for
    from mmtorchrl.eval.protocols import CHANNEL_SEED_INDEX

    if world not in CHANNEL_DP_WORLDS:
        raise ConfigError(f"channel dp: world {world!r}; allowed: {', '.join(CHANNEL_DP_WORLDS)}")
    env = MotorEnv(motor=motor, R=R, world=world, periodic=True, num_envs=runs, max_steps=None,
                   seed=seed + 30 + CHANNEL_SEED_INDEX[world])
    dp = ChannelTransportDP(env, settings, progress)
    td = start_state(env, torch.tensor([14.0, 5.0, 0.0]), torch.tensor([14.0, 1005.0]))
    r = rollout(env, ChannelDPPolicy(dp), td, steps_for(duration), record_every=None, progress=progress)
    y = (r["td"]["pose"][:, 1] - 5.0) / (duration * env.params.v_max)
    return dp, float(y.mean()), 1.96 * float(y.std()) / math.sqrt(runs)
