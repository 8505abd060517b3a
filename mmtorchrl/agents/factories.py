"""One-object factories from the Hydra config, after TorchRL's sota-implementations/ddpg/utils.py."""
from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import (
    LazyTensorStorage,
    TensorDictPrioritizedReplayBuffer,
    TensorDictReplayBuffer,
)
from torchrl.envs import Compose, InitTracker, RewardSum, TransformedEnv
from torchrl.modules import GRUModule, OrnsteinUhlenbeckProcessModule
from torchrl.modules.utils import get_primers_from_module
from torchrl.objectives import DDPGLoss, SoftUpdate, TD3Loss

from mmtorchrl.agents.curriculum import DistanceCurriculum
from mmtorchrl.agents.hindsight import RELABEL_KEYS, HindsightRelabeller, SequenceRelabeller
from mmtorchrl.agents.networks import Actor, Critic, NetConfig, recurrent_network
from mmtorchrl.errors import ConfigError, shown

LOSSES = ("ddpg", "td3")


# ====================================================================
# Environment
# --------------------------------------------------------------------

def make_train_env(base_env):
    """MotorEnv + InitTracker (OU noise resets per env at episode start) + RewardSum (episode return).
    The env counts steps and truncates itself, so no StepCounter."""
    return TransformedEnv(base_env, Compose(InitTracker(), RewardSum()))


def make_curriculum(cfg, env) -> DistanceCurriculum:
    """The distance curriculum of cfg.train.curriculum for `env` (its world size; targets no nearer than
    twice the arrival threshold)."""
    c = cfg.train.curriculum
    return DistanceCurriculum(env.world_size, float(c.T_s), float(c.T_e), float(c.T_d), enabled=bool(c.enabled),
                              min_distance=2 * env.task.threshold)


# ====================================================================
# Networks and exploration
# --------------------------------------------------------------------

def make_net_config(cfg, env) -> NetConfig:
    """NetConfig from cfg.agent and the env (motor, sensor size, task)."""
    a = cfg.agent
    encoder = a.encoder
    if encoder == "auto":
        encoder = "mlp" if env.obstacle_map is None else "cnn"
    return NetConfig(
        motor=env.motor, sensor_size=env.sensor_size, encoder=encoder,
        use_time=env.task.name == "timed_arrival", target_scale=1.0 / env.task.target_range,
        time_scale=1.0 / max(env.task.T_c, env.params.t_c),
        target_units=int(a.target_units), merge_units=int(a.merge_units), mlp_hidden=list(a.mlp_hidden),
        channels_last=bool(a.channels_last), memory=str(a.get("memory", "none")),
        memory_units=int(a.get("memory_units", 128)),
    )


def make_actor_critic(net: NetConfig, device="cpu"):
    """(actor, critic) TensorDictModules: actor writes "action", critic "state_action_value"; with
    `net.memory`, recurrent TensorDictSequentials (networks.recurrent_network)."""
    if net.recurrent:
        return recurrent_network(net, "actor").to(device), recurrent_network(net, "critic").to(device)
    actor = TensorDictModule(Actor(net), in_keys=net.in_keys, out_keys=["action"]).to(device)
    critic = TensorDictModule(Critic(net), in_keys=net.in_keys + ["action"],
                              out_keys=["state_action_value"]).to(device)
    return actor, critic


def make_exploration_policy(cfg, actor, action_spec, device="cpu"):
    """Actor + per-env OU noise (the paper's Table 1: volatility 0.5, reversion 0.15), reset at is_init,
    its scale annealed linearly from eps_init to eps_end over anneal_frames; actions clipped to the spec."""
    n = cfg.agent.noise
    anneal = int(n.anneal_frames) if n.anneal_frames else int(cfg.collector.total_frames)
    ou = ou_noise(cfg, action_spec, float(n.eps_init), float(n.eps_end), anneal, device)
    return TensorDictSequential(actor, ou), ou


def ou_noise(cfg, action_spec, eps_init: float, eps_end: float, anneal: int, device):
    """TorchRL's OU module with cfg.agent.noise's sigma, theta and dt, its scale going linearly from
    eps_init to eps_end over `anneal` frames."""
    n = cfg.agent.noise
    return OrnsteinUhlenbeckProcessModule(
        spec=action_spec, sigma=float(n.sigma), theta=float(n.theta), dt=float(n.dt), mu=0.0,
        eps_init=eps_init, eps_end=eps_end, annealing_num_steps=max(int(anneal), 1), safe=True, device=device,
    )


# ====================================================================
# Collector, replay, hindsight
# --------------------------------------------------------------------

def add_memory_primer(train_env, actor):
    """A recurrent actor's TensorDictPrimer on the training env: it zeroes the actor's state at every
    reset, and without it the collector would never feed the state back to the policy. No-op for a
    feed-forward actor."""
    if any(isinstance(m, GRUModule) for m in actor.modules()):
        train_env.append_transform(get_primers_from_module(actor))
    return train_env


def make_collector(cfg, train_env, policy, total_frames: int, device="cpu"):
    """Single-process Collector over the batched env. Batches are [num_envs, T] (split_trajs=False);
    no set_truncated: episodes that span batches are stitched by the HindsightRelabeller. A recurrent
    actor's primer is on the env already (add_memory_primer), so the collector registers none."""
    fpb = int(cfg.collector.frames_per_batch)
    n = train_env.batch_size[0]
    if fpb % n:
        raise ConfigError(f"collector.frames_per_batch: must be a multiple of env.num_envs ({n}), got {fpb}")
    total = -(-max(int(total_frames), fpb) // fpb) * fpb  # whole batches: the collector rounds up to them anyway
    return Collector(train_env, policy, frames_per_batch=fpb, total_frames=total,
                     split_trajs=False, device=device, init_random_frames=int(cfg.collector.init_random_frames),
                     auto_register_policy_transforms=False)


def replay_items(cfg, capacity: int, memory: bool = False) -> tuple[int, int]:
    """(storage items, items per sample) of a buffer holding `capacity` steps and sampling agent.batch_size
    steps: with `memory` the items are windows of replay.seq_len steps."""
    per_item = int(cfg.replay.seq_len) if memory else 1
    return max(capacity // per_item, 1), max(int(cfg.agent.batch_size) // per_item, 1)


def make_replay_buffer(cfg, device="cpu", memory: bool = False):
    """Prioritized (TensorDictPrioritizedReplayBuffer) or uniform replay on a LazyTensorStorage. With
    `memory`, the items are SequenceRelabeller's windows: capacity / seq_len of them, batch_size /
    seq_len per sample, so a sample holds agent.batch_size learning steps."""
    r, bs = cfg.replay, int(cfg.agent.batch_size)
    if memory and bs % int(r.seq_len):
        raise ConfigError(f"agent.batch_size: with agent.memory it counts learning steps in windows of "
                          f"replay.seq_len={int(r.seq_len)}, so it must be a multiple of it; got {bs}")
    cap, bs = replay_items(cfg, int(r.capacity), memory)
    storage = LazyTensorStorage(cap, device=device)
    if r.prioritized:
        return TensorDictPrioritizedReplayBuffer(alpha=float(r.alpha), beta=float(r.beta), eps=float(r.eps),
                                                 storage=storage, batch_size=bs, priority_key="td_error")
    return TensorDictReplayBuffer(storage=storage, batch_size=bs)


def make_relabeller(cfg, env, generator=None, memory: bool = False) -> HindsightRelabeller:
    """Hindsight relabelling of transitions, or of windows (SequenceRelabeller) for recurrent networks."""
    r = cfg.replay
    kw = dict(strategy=r.her_strategy, her_ratio=float(r.her_ratio), max_carry=int(r.max_carry), generator=generator)
    if memory:
        return SequenceRelabeller(env.goal_outcome, seq_len=int(r.seq_len), burn_in=int(r.burn_in), **kw)
    return HindsightRelabeller(env.goal_outcome, **kw)


def replay_keys(net: NetConfig, extra=()) -> list:
    """Keys stored in the replay buffer: what the networks read, root and next, plus relabelling keys
    and `extra` (imitation's labels)."""
    obs = list(net.in_keys)
    return sorted(set(obs + [("next", k) for k in obs] + ["action"] + RELABEL_KEYS + list(extra)), key=str)


# ====================================================================
# Loss and optimizers
# --------------------------------------------------------------------

class ForeachSoftUpdate(SoftUpdate):
    """torchrl's `SoftUpdate` (target <- target + tau (source - target), `lerp_`) done by one
    `torch._foreach_lerp_` over all parameters instead of torchrl's Python loop over a TensorDict of
    them: bit-identical targets (tests/agents/test_train.py), about 1 ms less per update for the 256-256
    MLP on this CPU. The Parameter objects are cached (their `.data` may move with `.to()`).

    Buffers (the `cnn` encoder's BatchNorm running mean and variance): torchrl's updater copies them
    once at its first step and then leaves them out (it keeps only entries whose source requires a
    gradient), so the target networks normalised with their initial statistics for the whole run.
    Here they are copied from the online networks at every update, as Stable-Baselines3 does
    (a hard copy: interpolating running statistics has no meaning)."""

    _pairs = None
    _buffers = ((), ())

    def step(self) -> None:
        if not self.initialized or self._pairs is None:
            super().step()  # torchrl's checks and its first update
            keys = list(self._sources.keys(True, True))
            self._pairs = ([self._targets.get(("target_" + k[0], *k[1:])) for k in keys],
                           [self._sources.get(k) for k in keys])
            self._buffers = self._buffer_pairs()
            self._copy_buffers()
            return
        targets, sources = self._pairs
        with torch.no_grad():
            torch._foreach_lerp_(targets, sources, 1.0 - self.eps)
        self._copy_buffers()

    def _buffer_pairs(self):
        targets, sources = [], []
        for name in self._source_names:
            online, target = getattr(self.loss_module, name), getattr(self.loss_module, "target_" + name)
            params = set(self._sources.get(name).keys(True, True)) if name in self._sources.keys() else set()
            for k in online.keys(True, True):
                if k not in params:
                    targets.append(target.get(k))
                    sources.append(online.get(k))
        return targets, sources

    def _copy_buffers(self):
        with torch.no_grad():
            for t, src in zip(*self._buffers):
                t.copy_(src)


def make_loss(cfg, actor, critic, action_spec):
    """(loss_module, target_updater): DDPGLoss or TD3Loss with a soft target update of tau (the
    paper's beta; torchrl's eps = 1 - tau)."""
    a = cfg.agent
    if a.loss not in LOSSES:
        raise ConfigError(f"agent.loss: unknown loss {shown(a.loss)}; allowed: {', '.join(LOSSES)}")
    memory = str(a.get("memory", "none")) != "none"
    if memory and a.loss != "td3":
        raise ConfigError(f"agent.loss: recurrent networks (agent.memory={a.memory}) train with td3; got {a.loss}; "
                          f"allowed with memory: td3")
    if a.loss == "ddpg":
        loss = DDPGLoss(actor, critic, loss_function=a.loss_function, delay_actor=True, delay_value=True)
    else:
        # one env's spec: the batched env's spec has a leading num_envs dimension
        spec = action_spec[(0,) * (action_spec.ndim - 1)] if action_spec.ndim > 1 else action_spec
        loss = TD3Loss(actor, critic, action_spec=spec, num_qvalue_nets=2,
                       policy_noise=float(a.td3.policy_noise), noise_clip=float(a.td3.noise_clip),
                       loss_function=a.loss_function, delay_actor=True, delay_qvalue=True,
                       deactivate_vmap=True)
    loss.make_value_estimator(gamma=float(a.gamma))
    if memory:  # windows [B, W]: only the learning steps (SequenceRelabeller's loss_mask) enter the losses
        loss.loss_mask_key = "loss_mask"
    return loss, ForeachSoftUpdate(loss, tau=float(a.tau))


def make_optimizer(cfg, loss):
    """(actor optimizer, critic optimizer): Adam with the paper's lr 2.5e-4 by default; `foreach`
    (one kernel call per step for all tensors; on the CPU bit-identical to torch's per-tensor default
    and faster for these small nets, on CUDA torch's default anyway)."""
    a = cfg.agent
    actor_params = list(loss.actor_network_params.values(True, True))
    critic_td = loss.value_network_params if hasattr(loss, "value_network_params") else loss.qvalue_network_params
    critic_params = list(critic_td.values(True, True))
    opt_actor = torch.optim.Adam(actor_params, lr=float(a.lr_actor), foreach=True)
    opt_critic = torch.optim.Adam(critic_params, lr=float(a.lr_critic), foreach=True)
    return opt_actor, opt_critic
