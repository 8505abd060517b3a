"""Actor and critic networks (paper Methods 5.1.2-5.1.3), a small strided conv net (`cnn_small`, the
channel recipes': 6-12x the paper conv net's updates/s on this CPU), a sensor-free MLP for free space
and an MLP on the flattened sensor (`mlp_sensor`: 9-24x, but it did not learn the channels); speeds
from benchmarks/train_throughput.py, docs/BENCHMARKS.md.

Inputs are read from MotorEnv tensordict keys: "target" (motor frame, scaled by 1/target_range),
"sensor" (1 x W x W uint8, cnn and mlp_sensor encoders only) and, for the timed task, "time" (scaled by 1/T_c).

BatchNorm must not couple motors: `MotorBatchNorm2d` uses batch statistics only in a gradient
step of the online networks (train mode, grad enabled, weights that require grad). Collection
and evaluation (no grad) and the loss's target networks (detached parameters) always use the
running statistics, so one motor's action never depends on another motor's image, whatever
mode the module is in.
"""
from __future__ import annotations

import contextlib
from dataclasses import asdict, dataclass, field

import torch
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torch.nn import functional as F
from torchrl.modules import GRUModule

from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.physics.motors import ACTION_DIMS, mirror_action

ENCODERS = ("cnn", "cnn_small", "mlp", "mlp_sensor")
MEMORIES = ("none", "gru")
SENSOR_ENCODERS = ("cnn", "cnn_small", "mlp_sensor")  # encoders that read the sensor image


class MotorBatchNorm2d(nn.BatchNorm2d):
    """BatchNorm2d that normalises with batch statistics only inside a gradient step."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        batch_stats = (self.training and torch.is_grad_enabled() and self.weight is not None
                       and self.weight.requires_grad)
        if batch_stats:
            return super().forward(x)
        return F.batch_norm(x, self.running_mean, self.running_var, self.weight, self.bias, False, 0.0, self.eps)


class PaperConvEncoder(nn.Module):
    """conv 32 (2x2, stride 1, pad 1) -> BN -> ReLU -> maxpool 2 -> conv 64 (same) -> BN -> ReLU -> maxpool 2."""

    def __init__(self, sensor_size: int, channels_last: bool = True):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(1, 32, 2, 1, 1), MotorBatchNorm2d(32), nn.ReLU(), nn.MaxPool2d(2),
            nn.Conv2d(32, 64, 2, 1, 1), MotorBatchNorm2d(64), nn.ReLU(), nn.MaxPool2d(2),
            nn.Flatten(),
        )
        self.channels_last = channels_last
        side = ((sensor_size + 1) // 2 + 1) // 2
        self.out_features = 64 * side * side
        if channels_last:
            self.net.to(memory_format=torch.channels_last)

    def forward(self, sensor: torch.Tensor) -> torch.Tensor:
        batch, x = _images(sensor)
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return self.net(x).reshape(*batch, self.out_features)


def _images(sensor: torch.Tensor):
    """(leading batch shape, float (B, 1, W, W) images) of a sensor tensor (..., 1, W, W)."""
    return sensor.shape[:-3], sensor.reshape(-1, *sensor.shape[-3:]).to(torch.float32)


class SmallConvEncoder(nn.Module):
    """conv 16 (4x4, stride 2) -> ReLU -> conv 32 (3x3, stride 2) -> ReLU: strided convs instead of the
    paper's stride-1 convs and max pools, and no BatchNorm, so one motor never sees another's image
    and a batch-256 update costs a fraction of the paper net's (benchmarks/train_throughput.py)."""

    def __init__(self, sensor_size: int):
        super().__init__()
        self.net = nn.Sequential(nn.Conv2d(1, 16, 4, 2), nn.ReLU(), nn.Conv2d(16, 32, 3, 2), nn.ReLU(), nn.Flatten())
        side = ((sensor_size - 4) // 2 + 1 - 3) // 2 + 1
        if side < 1:
            raise ConfigError(f"agent.encoder: cnn_small needs env.sensor_size >= 8, got {sensor_size}")
        self.out_features = 32 * side * side

    def forward(self, sensor: torch.Tensor) -> torch.Tensor:
        batch, x = _images(sensor)
        return self.net(x).reshape(*batch, self.out_features)


@dataclass
class NetConfig:
    """Everything needed to rebuild the networks (stored in checkpoints)."""

    motor: str
    sensor_size: int = 30
    encoder: str = "mlp"  # cnn (paper), cnn_small (strided convs -> MLP), mlp (ignores the sensor; free space),
    # mlp_sensor (MLP on target + flat sensor)
    use_time: bool = False  # timed arrival: elapsed time is an input
    target_scale: float = 1.0 / 30.0  # target input scaling (1 / target_range)
    time_scale: float = 1.0 / 5.0  # time input scaling (1 / T_c)
    target_units: int = 32  # paper: target (critic: target + action) -> FC 32
    merge_units: int = 64  # paper: merged features -> FC 64
    mlp_hidden: list = field(default_factory=lambda: [256, 256])  # mlp encoder hidden layers
    channels_last: bool = True  # conv encoder memory layout (about 2x faster on CPU)
    mirror: bool = False  # mirror-symmetric actor, as exported by `ship --mirror` (see `mirror_observation`)
    memory: str = "none"  # none: feed-forward; gru: a GRU between the features and the head (RecurrentNets)
    memory_units: int = 128  # the GRU's hidden state size

    def __post_init__(self):
        if self.motor not in ACTION_DIMS:
            raise ConfigError(f"agent.motor: unknown motor {shown(self.motor)}; allowed: {', '.join(ACTION_DIMS)}")
        if self.encoder not in ENCODERS:
            raise ConfigError(f"agent.encoder: unknown encoder {shown(self.encoder)}; allowed: auto, {', '.join(ENCODERS)}")
        self.mlp_hidden = [int(h) for h in self.mlp_hidden]
        if self.memory not in MEMORIES:
            raise ConfigError(f"agent.memory: unknown memory {shown(self.memory)}; allowed: {', '.join(MEMORIES)}")
        if self.recurrent and self.mirror:
            raise ConfigError("agent.memory: a mirror-symmetric actor has no recurrent form; allowed with mirror: none")
        if self.recurrent and self.encoder == "cnn":
            raise ConfigError("agent.encoder: memory=gru reads the sensor with cnn_small or mlp_sensor; "
                              "allowed with memory=gru: cnn_small, mlp, mlp_sensor")
        if self.recurrent and (int(self.memory_units) < 1 or len(self.mlp_hidden) < 1):
            raise ConfigError(f"agent.memory_units: allowed: an integer >= 1 with memory=gru (and a non-empty "
                              f"agent.mlp_hidden), got {shown(self.memory_units)}")
        self.memory_units = int(self.memory_units)

    @property
    def recurrent(self) -> bool:
        return self.memory != "none"

    @property
    def action_dim(self) -> int:
        return ACTION_DIMS[self.motor]

    @property
    def in_keys(self) -> list:
        keys = ["target"] + (["sensor"] if self.uses_sensor else []) + (["time"] if self.use_time else [])
        return keys

    @property
    def uses_sensor(self) -> bool:
        return self.encoder in SENSOR_ENCODERS

    def to_dict(self) -> dict:
        return asdict(self)


def mirror_observation(target, sensor):
    """The observation of the motor's mirror image (reflected about its own axis): the target's
    lateral component negated, the sensor's columns (left/right of the axis) reversed. In free space
    the dynamics commute with this reflection, so the optimal policy is equivariant: a mirrored
    observation calls for the mirrored action (w' -> -w', v' unchanged)."""
    return target * target.new_tensor([1.0, -1.0]), None if sensor is None else sensor.flip(-1)


def _with_mirror(target, sensor, time):
    """Inputs stacked with their mirror image on a new leading dim: one forward pass gives both."""
    mt, ms = mirror_observation(target, sensor)
    pair = lambda a, b: None if a is None else torch.stack([a, b])  # noqa: E731
    return pair(target, mt), pair(sensor, ms), pair(time, time)


def _vector_size(cfg: NetConfig, encoder, extra_in: int = 0) -> int:
    """The width of `_vector`: target (+ time, + extra_in action dims) (+ the flat sensor for mlp_sensor,
    the conv features for cnn_small; the paper conv net's features are merged later, not here)."""
    n_img = {"mlp_sensor": cfg.sensor_size ** 2, "cnn_small": getattr(encoder, "out_features", 0)}
    return 2 + (1 if cfg.use_time else 0) + extra_in + n_img.get(cfg.encoder, 0)


def _vector(cfg: NetConfig, encoder, target, sensor, time, action=None):
    """cat(target * scale [, time * scale] [, action] [, flat sensor: mlp_sensor] [, conv features: cnn_small])."""
    parts = [target * cfg.target_scale]
    if cfg.use_time:
        parts.append(time * cfg.time_scale)
    if action is not None:
        parts.append(action)
    if cfg.encoder == "mlp_sensor":
        parts.append(sensor.reshape(*sensor.shape[:-3], -1).to(target.dtype))
    if cfg.encoder == "cnn_small":
        parts.append(encoder(sensor))
    return torch.cat(parts, -1)


def _mlp(n: int, hidden, out: int) -> nn.Sequential:
    layers = []
    for h in hidden:
        layers += [nn.Linear(n, h), nn.ReLU()]
        n = h
    return nn.Sequential(*layers, nn.Linear(n, out))


class _Body(nn.Module):
    """Shared layout of actor and critic: encoder(sensor) (+) FC(target [+ action]) -> FC -> out."""

    def __init__(self, cfg: NetConfig, extra_in: int, out: int):
        super().__init__()
        self.cfg = cfg
        if cfg.encoder == "cnn":
            self.encoder = PaperConvEncoder(cfg.sensor_size, cfg.channels_last)
            self.vec = nn.Sequential(nn.Linear(_vector_size(cfg, None, extra_in), cfg.target_units), nn.ReLU())
            self.head = nn.Sequential(nn.Linear(self.encoder.out_features + cfg.target_units, cfg.merge_units),
                                      nn.ReLU(), nn.Linear(cfg.merge_units, out))
        else:  # mlp: target (+ time, action); mlp_sensor: also the W x W sensor, flattened;
            # cnn_small: also the small conv encoder's features
            self.encoder = SmallConvEncoder(cfg.sensor_size) if cfg.encoder == "cnn_small" else None
            self.head = _mlp(_vector_size(cfg, self.encoder, extra_in), cfg.mlp_hidden, out)

    def features(self, target, sensor, time, action=None):
        vec = _vector(self.cfg, self.encoder, target, sensor, time, action)
        if self.cfg.encoder != "cnn":
            return self.head(vec)
        return self.head(torch.cat([self.encoder(sensor), self.vec(vec)], -1))


class _Squashed(nn.Module):
    """An actor's output layer: tanh for w', sigmoid for v' (only the dimensions the motor has), and the
    recording of pre-activations for the trainer's `agent.preact_l2` penalty."""

    def _squash(self, out):
        if self.cfg.motor == "full_control":
            return torch.cat([torch.tanh(out[..., :1]), torch.sigmoid(out[..., 1:])], -1)
        if self.cfg.motor == "rotor":
            return torch.tanh(out)
        return torch.sigmoid(out)

    @contextlib.contextmanager
    def recording_pre_activation(self):
        """Within the block, every forward that builds a graph (the loss's actor term; not the no-grad
        target network or collection) appends its pre-activation to the yielded list, so the trainer's
        `agent.preact_l2` penalty reuses it instead of running the actor a second time."""
        self._recorded = []
        try:
            yield self._recorded
        finally:
            del self._recorded

    def _record(self, out):
        recorded = self.__dict__.get("_recorded")
        if recorded is not None and out.requires_grad:
            recorded.append(out)


class Actor(_Squashed):
    """Deterministic policy: tanh for w', sigmoid for v' (only the dimensions the motor has)."""

    def __init__(self, cfg: NetConfig):
        super().__init__()
        self.cfg = cfg
        self.body = _Body(cfg, 0, cfg.action_dim)

    def pre_activation(self, target, *rest):
        """Outputs before tanh / sigmoid (penalised in training so they do not saturate); with
        `mirror`, those of the observation and of its mirror image, stacked on a new leading dim."""
        sensor, time = _split_rest(self.cfg, rest)
        if self.cfg.mirror:
            target, sensor, time = _with_mirror(target, sensor, time)
        return self.body.features(target, sensor, time)

    def forward(self, target, *rest):
        out = self.pre_activation(target, *rest)
        self._record(out)
        if self.cfg.mirror:  # equivariant by construction: mirror(actor(mirror(s))) == actor(s)
            return 0.5 * (self._squash(out[0]) + mirror_action(self.cfg.motor, self._squash(out[1])))
        return self._squash(out)


class Critic(nn.Module):
    """Q(s, a): the target input is concatenated with the action (paper 5.1.3)."""

    def __init__(self, cfg: NetConfig):
        super().__init__()
        self.cfg = cfg
        self.body = _Body(cfg, cfg.action_dim, 1)

    def forward(self, target, *rest):
        *obs, action = rest
        sensor, time = _split_rest(self.cfg, obs)
        return self.body.features(target, sensor, time, action)


def _split_rest(cfg: NetConfig, rest):
    rest = list(rest)
    sensor = rest.pop(0) if cfg.uses_sensor else None
    time = rest.pop(0) if cfg.use_time else None
    return sensor, time


# ====================================================================
# Recurrent networks (agent.memory=gru)
# --------------------------------------------------------------------
# Each network is a TensorDictSequential: features (target [+ time] and the sensor encoder's
# output -> FC mlp_hidden[0] -> ReLU) -> torchrl GRUModule (memory_units) -> head on
# cat(memory, features) [+ action for the critic] -> FC mlp_hidden[1:] -> out. The actor's state is
# "actor_rs", the critic's "critic_rs": the critic never reads the actor's state. Both are
# recurrent, since a feed-forward critic cannot tell two histories with the same view apart and
# would give the actor's memory no gradient. "is_init" (InitTracker's key in training, step_count == 0
# in `with_step_init`) zeroes a state at an episode's first step.

def hidden_key(role: str) -> str:
    """The recurrent state key of a network ("actor" or "critic")."""
    return f"{role}_rs"


class _Features(nn.Module):
    """The input layer of a recurrent network: FC(target * scale [+ time * scale] + sensor features) -> ReLU."""

    def __init__(self, cfg: NetConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = SmallConvEncoder(cfg.sensor_size) if cfg.encoder == "cnn_small" else None
        self.fc = nn.Sequential(nn.Linear(_vector_size(cfg, self.encoder), cfg.mlp_hidden[0]), nn.ReLU())

    def forward(self, target, *rest):
        sensor, time = _split_rest(self.cfg, rest)
        return self.fc(_vector(self.cfg, self.encoder, target, sensor, time))


class RecurrentActorHead(_Squashed):
    """The recurrent actor's head: MLP(cat(memory, features)) -> tanh / sigmoid."""

    def __init__(self, cfg: NetConfig):
        super().__init__()
        self.cfg = cfg
        self.mlp = _mlp(cfg.memory_units + cfg.mlp_hidden[0], cfg.mlp_hidden[1:], cfg.action_dim)

    def forward(self, memory, features):
        out = self.mlp(torch.cat([memory, features], -1))
        self._record(out)
        return self._squash(out)


class RecurrentCriticHead(nn.Module):
    """The recurrent critic's head: MLP(cat(memory, features, action)) -> Q."""

    def __init__(self, cfg: NetConfig):
        super().__init__()
        self.mlp = _mlp(cfg.memory_units + cfg.mlp_hidden[0] + cfg.action_dim, cfg.mlp_hidden[1:], 1)

    def forward(self, memory, features, action):
        return self.mlp(torch.cat([memory, features, action], -1))


def recurrent_network(cfg: NetConfig, role: str):
    """The recurrent actor ("actor": writes "action") or critic ("critic": reads "action", writes
    "state_action_value"), each writing its next state ("next", "<role>_rs")."""
    rs = hidden_key(role)
    features = TensorDictModule(_Features(cfg), in_keys=cfg.in_keys, out_keys=[f"{role}_features"])
    gru = GRUModule(input_size=cfg.mlp_hidden[0], hidden_size=cfg.memory_units,
                    in_keys=[f"{role}_features", rs, "is_init"], out_keys=[f"{role}_memory", ("next", rs)])
    if role == "actor":
        head = TensorDictModule(RecurrentActorHead(cfg), in_keys=[f"{role}_memory", f"{role}_features"],
                                out_keys=["action"])
    else:
        head = TensorDictModule(RecurrentCriticHead(cfg), in_keys=[f"{role}_memory", f"{role}_features", "action"],
                                out_keys=["state_action_value"])
    return TensorDictSequential(features, gru, head)


def policy_head(actor):
    """The module of a training actor (TensorDictModule or recurrent TensorDictSequential) that owns
    `recording_pre_activation`."""
    module = actor.module
    if isinstance(module, nn.ModuleList):  # recurrent: features, GRU, head
        return module[-1].module
    return module


def with_step_init(actor):
    """`actor` as a policy for a plain MotorEnv tensordict (evaluation, rollouts): a recurrent actor
    gets "is_init" = (step_count == 0) before each call, so its state is zeroed at the first step of an
    episode and carried in the tensordict ("actor_rs", which step_mdp brings from "next") after it. A
    feed-forward actor is returned as it is."""
    if not isinstance(getattr(actor, "module", None), nn.ModuleList):
        return actor
    return TensorDictSequential(StepInit(), actor)


class StepInit(TensorDictModuleBase):
    """Writes "is_init" = (step_count == 0): the start of an episode, from MotorEnv's own counter (a
    tensordict without step_count keeps the "is_init" it holds)."""

    in_keys, out_keys = ["step_count"], ["is_init"]

    def forward(self, tensordict):
        count = tensordict.get("step_count", None)
        if count is not None:
            tensordict.set("is_init", count == 0)
        elif "is_init" not in tensordict.keys():
            raise ConfigError("recurrent policy: the tensordict holds neither step_count nor is_init (an episode's "
                              "first step); step a MotorEnv, or add torchrl's InitTracker to the env")
        return tensordict
