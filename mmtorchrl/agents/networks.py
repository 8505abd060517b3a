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
from torch import nn
from torch.nn import functional as F

from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.physics.motors import ACTION_DIMS, mirror_action

ENCODERS = ("cnn", "cnn_small", "mlp", "mlp_sensor")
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

    def __post_init__(self):
        if self.motor not in ACTION_DIMS:
            raise ConfigError(f"agent.motor: unknown motor {shown(self.motor)}; allowed: {', '.join(ACTION_DIMS)}")
        if self.encoder not in ENCODERS:
            raise ConfigError(f"agent.encoder: unknown encoder {shown(self.encoder)}; allowed: auto, {', '.join(ENCODERS)}")
        self.mlp_hidden = [int(h) for h in self.mlp_hidden]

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


class _Body(nn.Module):
    """Shared layout of actor and critic: encoder(sensor) (+) FC(target [+ action]) -> FC -> out."""

    def __init__(self, cfg: NetConfig, extra_in: int, out: int):
        super().__init__()
        self.cfg = cfg
        n_vec = 2 + (1 if cfg.use_time else 0) + extra_in
        if cfg.encoder == "cnn":
            self.encoder = PaperConvEncoder(cfg.sensor_size, cfg.channels_last)
            self.vec = nn.Sequential(nn.Linear(n_vec, cfg.target_units), nn.ReLU())
            self.head = nn.Sequential(nn.Linear(self.encoder.out_features + cfg.target_units, cfg.merge_units),
                                      nn.ReLU(), nn.Linear(cfg.merge_units, out))
        else:  # mlp: target (+ time, action); mlp_sensor: also the W x W sensor, flattened;
            # cnn_small: also the small conv encoder's features
            self.encoder = SmallConvEncoder(cfg.sensor_size) if cfg.encoder == "cnn_small" else None
            n_img = {"mlp_sensor": cfg.sensor_size ** 2, "cnn_small": getattr(self.encoder, "out_features", 0)}
            layers, n = [], n_vec + n_img.get(cfg.encoder, 0)
            for h in cfg.mlp_hidden:
                layers += [nn.Linear(n, h), nn.ReLU()]
                n = h
            self.head = nn.Sequential(*layers, nn.Linear(n, out))

    def features(self, target, sensor, time, action=None):
        parts = [target * self.cfg.target_scale]
        if self.cfg.use_time:
            parts.append(time * self.cfg.time_scale)
        if action is not None:
            parts.append(action)
        if self.cfg.encoder == "mlp_sensor":
            parts.append(sensor.reshape(*sensor.shape[:-3], -1).to(target.dtype))
        if self.cfg.encoder == "cnn_small":
            parts.append(self.encoder(sensor))
        vec = torch.cat(parts, -1)
        if self.cfg.encoder != "cnn":
            return self.head(vec)
        return self.head(torch.cat([self.encoder(sensor), self.vec(vec)], -1))


class Actor(nn.Module):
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

    def forward(self, target, *rest):
        out = self.pre_activation(target, *rest)
        recorded = self.__dict__.get("_recorded")
        if recorded is not None and out.requires_grad:
            recorded.append(out)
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
