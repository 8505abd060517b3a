"""Range checks of the numeric config fields of train.py and evaluate.py, before any work starts.

A bad number (`agent.batch_size=0`, `agent.gamma=2`, `collector.total_frames=-5`,
`evaluate.local.runs=-1`, `seed=abc`) becomes one ConfigError naming the field and what it allows,
instead of a traceback from deep inside torch or a run that silently does nothing. The fields that
other modules already check where they are used, before any work (motor, world, task, env.*, ...),
are not repeated here; those used only once training runs (the demonstrator's) are.
"""
from __future__ import annotations

import math

import numpy as np
from omegaconf import OmegaConf

from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.names import BASELINE_KINDS

_ABSENT = object()
INT_LIMIT = 2**63  # integers go to torch and numpy as int64: beyond it they overflow deep inside them

# rule -> (integer required, test, words for the error)
KINDS = {
    "int": (True, lambda v: True, "an integer"),
    "int>=0": (True, lambda v: v >= 0, "an integer >= 0"),
    "int>=1": (True, lambda v: v >= 1, "an integer >= 1"),
    "int>=2": (True, lambda v: v >= 2, "an integer >= 2"),
    "int>=4": (True, lambda v: v >= 4, "an integer >= 4"),
    ">0": (False, lambda v: v > 0, "a number > 0"),
    ">=0": (False, lambda v: v >= 0, "a number >= 0"),
    "(0,1]": (False, lambda v: 0 < v <= 1, "a number in (0, 1]"),
    "[0,1]": (False, lambda v: 0 <= v <= 1, "a number in [0, 1]"),
    "[0,1)": (False, lambda v: 0 <= v < 1, "a number in [0, 1)"),
    "(0,pi]": (False, lambda v: 0 < v <= math.pi, "a number in (0, pi]"),
    "finite": (False, lambda v: True, "a finite number"),
}

TRAIN_RULES = {
    "env.seed": "int>=0",  # numpy's seeding refuses negative seeds (a traceback from deep inside it)
    "agent.channels_last": "bool", "replay.prioritized": "bool",
    "train.curriculum.enabled": "bool", "train.logger.progress": "bool",
    "train.logger.backend": ("tensorboard", "csv", "wandb", "mlflow", "none"),
    "train.checkpoint.save_replay": "bool", "train.eval.target_actor": "bool",
    "agent.batch_size": "int>=1", "agent.lr_actor": ">0", "agent.lr_critic": ">0",
    "agent.gamma": "(0,1]", "agent.tau": "(0,1]", "agent.preact_l2": ">=0",
    "agent.target_units": "int>=1", "agent.merge_units": "int>=1", "agent.mlp_hidden": "list of int>=1",
    "agent.loss_function": ("l2", "smooth_l1", "l1"), "agent.memory": ("none", "gru"),
    "agent.memory_units": "int>=1", "replay.seq_len": "int>=1", "replay.burn_in": "int>=0",
    "agent.noise.sigma": ">=0", "agent.noise.theta": ">=0", "agent.noise.dt": ">0",
    "agent.noise.eps_init": ">=0", "agent.noise.eps_end": ">=0", "agent.noise.anneal_frames": "int>=0|null",
    "agent.td3.policy_noise": ">=0", "agent.td3.noise_clip": ">=0", "agent.td3.actor_delay": "int>=1",
    "agent.critic_warmup": "int>=0",
    "train.eval.transport_runs": "int>=0",
    "motor.total_frames": "int>=1",  # before collector.total_frames, its default: a bad value is named where it was given
    "collector.total_frames": "int>=1", "collector.frames_per_batch": "int>=1",
    "collector.updates_per_batch": "int>=0", "collector.warmup_transitions": "int>=0",
    "collector.init_random_frames": "int>=0", "motor.R": ">0", "motor.max_steps": "int>=1|null",
    "motor.curriculum_T_d": ">0",
    "imitation.frames": "int>=0", "imitation.noise": ">=0", "imitation.label": "bool", "imitation.bc_weight": ">=0",
    "imitation.bc_capacity": "int>=0", "imitation.pretrain_updates": "int>=0",
    # the demonstrator is built only once training runs: its settings are checked here, with the rest
    "imitation.demonstrator": BASELINE_KINDS,
    "imitation.demonstrator_params": "fields of mmtorchrl.controllers.params.BaselineParams",
    "imitation.dp": "fields of mmtorchrl.controllers.dp.DPSettings",
    "replay.capacity": "int>=1", "replay.alpha": ">=0", "replay.beta": "[0,1]", "replay.eps": ">0",
    "replay.max_carry": "int>=1", "replay.her_ratio": "[0,1)",
    "train.threads": "int>=1|null",
    "train.curriculum.T_s": ">0", "train.curriculum.T_e": ">0", "train.curriculum.T_d": ">0",
    "train.eval.every_frames": "int>=0", "train.eval.num_episodes": "int>=0", "train.eval.seed": "int>=0",
    "train.eval.maps_seed": "int>=0|null",
    "train.eval.max_distance": ">0|null", "train.eval.min_distance": ">0|null",
    "train.eval.criterion": ("success", "window"), "train.eval.window": ">0",
    "train.checkpoint.every_frames": "int>=0",
    "ship.actor": ("online", "target", "best"), "ship.mirror": "bool",
}

EVALUATE_RULES = {
    "seed": "int>=0", "progress": "bool", "tensorboard": "bool", "evaluate.local.animation": "bool",
    "device": "device", "backend": ("auto", "torch", "numba"), "threads": "int>=1|null",
    "evaluate.local.targets": "list of xy", "evaluate.local.targets_translator": "list of xy",
    "evaluate.free_space.goal": "xy", "evaluate.localization.goal": "xy", "evaluate.timed_arrival.goal": "xy",
    "evaluate.channels.start": "xytheta", "evaluate.channels.worlds": "list of channel",
    "evaluate.policy_maps.extent": ">0", "evaluate.policy_maps.points": "int>=2",
    "evaluate.steering.distance": ">0", "evaluate.steering.points": "int>=2",
    "evaluate.local.duration": ">0", "evaluate.local.animation_frames": "int>=1",
    "evaluate.local.ahead_distance": ">0", "evaluate.local.runs": "int>=1",
    "evaluate.local.distance_duration": ">0", "evaluate.local.steady_from": ">=0",
    "evaluate.free_space.runs": "int>=1", "evaluate.free_space.duration": ">0",
    "evaluate.free_space.record_every": "int>=1", "evaluate.free_space.show": "int>=0",
    "evaluate.localization.runs": "int>=1", "evaluate.localization.duration": ">0",
    "evaluate.localization.warmup": ">=0",
    "evaluate.localization.lambdas": "list of >=0",  # an empty list evaluated nothing and wrote an empty figure
    "evaluate.channels.first_passage_runs": "int>=1", "evaluate.channels.first_passage_max": ">0",
    "evaluate.channels.transport_runs": "int>=1", "evaluate.channels.transport_duration": ">0",
    "evaluate.channels.transport_goal_distance": ">0", "evaluate.channels.record_every": "int>=1",
    "evaluate.channels.show": "int>=0", "evaluate.channels.bins": "int>=1",
    "evaluate.timed_arrival.runs": "int>=1", "evaluate.timed_arrival.T_c": ">=0",
    "evaluate.timed_arrival.window": ">0", "evaluate.timed_arrival.max_duration": ">0",
    "evaluate.timed_arrival.show": "int>=0", "evaluate.timed_arrival.bins": "int>=1",
    # the lists of evaluate.generalisation (families, fixed, channel_policies): mmtorchrl.eval.splits.check_settings
    "evaluate.generalisation.split": ("train", "validation", "test"), "evaluate.generalisation.maps": "int>=1",
    "evaluate.generalisation.runs": "int>=1", "evaluate.generalisation.fixed_runs": "int>=1",
    "evaluate.generalisation.show": "int>=0",
    "evaluate.generalisation.time_limit": ">0", "evaluate.generalisation.channel_start": "xy",
}


CHOICES = {"channel": ("square_channel", "cross_channel")}  # named string choices of "list of <name>"
POINTS = {"xy": (2, "x, y"), "xytheta": (3, "x, y, theta")}  # a point: a list of this many finite numbers


def is_number(value) -> bool:
    """A finite real number, not a bool (an int beyond float range counts as not finite)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def check_value(key: str, value, rule):
    """Raise ConfigError unless `value` satisfies `rule`: a KINDS key, optionally with '|null';
    'bool'; 'device' (cpu, cuda, cuda:N, and there); a POINTS name; 'list of <rule or CHOICES name>'
    (a non-empty list); 'fields of <module>.<dataclass>' (a mapping of some of its fields, each within
    its RULES); or a tuple of the allowed strings."""
    if isinstance(rule, tuple):
        if not isinstance(value, str) or value not in rule:
            raise ConfigError(f"{key}: unknown {shown(value)}; allowed: {', '.join(rule)}")
        return
    if rule.startswith("list of "):
        is_list = OmegaConf.is_list(value) or isinstance(value, (list, tuple))
        if not is_list or len(value) == 0:
            raise ConfigError(f"{key}: must be a non-empty list, got {shown(value)}")
        inner = rule[len("list of "):]
        for i, v in enumerate(value):
            check_value(f"{key}[{i}]", v, CHOICES.get(inner, inner))
        return
    if rule.startswith("fields of "):
        import importlib

        module, _, name = rule[len("fields of "):].rpartition(".")
        cls = getattr(importlib.import_module(module), name)
        if value is None:
            return
        if not (OmegaConf.is_dict(value) or isinstance(value, dict)):
            raise ConfigError(f"{key}: must be a mapping of {name} fields ({', '.join(cls.RULES)}), got {shown(value)}")
        check_given(cls, {str(k): v for k, v in value.items() if v is not None}, key)
        return
    if rule in POINTS:
        n, names = POINTS[rule]
        is_list = OmegaConf.is_list(value) or isinstance(value, (list, tuple))
        if not is_list or len(value) != n or not all(is_number(v) for v in value):
            raise ConfigError(f"{key}: must be a list of {n} finite numbers [{names}], got {shown(value)}")
        return
    kind, _, null = rule.partition("|")
    if value is None and null == "null":
        return
    if kind == "device":  # "cpu" needs no torch: the command line's check stays light
        if value != "cpu":
            check_device(key, value)
        return
    if kind == "bool":  # `periodic=yes` or `brownian=maybe` arrive as strings, which are all "true"
        if not isinstance(value, (bool, np.bool_)):
            raise ConfigError(f"{key}: must be true or false{' or null' if null else ''}, got {shown(value)}")
        return
    integer, test, words = KINDS[kind]
    words += " or null" if null else ""
    ok = is_number(value)
    if ok and integer:
        ok = float(value).is_integer()  # 3e5 from the command line is the float 300000.0
    if not ok or not test(value):
        raise ConfigError(f"{key}: must be {words}, got {shown(value)}")
    if integer and not -INT_LIMIT < value < INT_LIMIT:
        raise ConfigError(f"{key}: must be {words} and smaller than 2**63 in size (int64), got {shown(value)}")


def check_device(key: str, value):
    """The torch.device of `value` (cpu, cuda, cuda:N; a torch.device), or a one-line ConfigError;
    cuda only where there is one."""
    import torch

    try:
        device = torch.device(value) if isinstance(value, (str, torch.device)) else None
    except (RuntimeError, TypeError, ValueError):
        device = None
    if device is None or device.type not in ("cpu", "cuda"):
        raise ConfigError(f"{key}: unknown device {shown(value)}; allowed: cpu, cuda, cuda:N")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"{key}: 'cuda' requested but no CUDA device is available; use {key}=cpu")
    return device


def check_dataclass(obj, rules: dict, prefix: str):
    """check_value for each field of a dataclass instance `obj` that `rules` names, as `prefix.field`;
    an integer field given as a whole float (3e5 from the command line) becomes an int."""
    for name, rule in rules.items():
        value = getattr(obj, name)
        check_value(f"{prefix}.{name}", value, rule)
        if isinstance(rule, str) and rule.startswith("int") and isinstance(value, float):
            object.__setattr__(obj, name, int(value))


def check_given(cls, given: dict, field: str) -> dict:
    """`given` (fields of the dataclass `cls`, from the config node `field`) if every key is a field and
    every value within `cls.RULES`; else a one-line ConfigError naming the field and what is allowed.
    Checked before any work: the objects are built later, where they are used."""
    unknown = set(given) - set(cls.__dataclass_fields__)
    if unknown:
        raise ConfigError(f"{field}: unknown {shown(sorted(unknown))}; allowed: {', '.join(cls.__dataclass_fields__)}")
    for k, v in given.items():
        check_value(f"{field}.{k}", v, cls.RULES[k])
    return given


def check_config(cfg, rules: dict):
    """Check every field of `rules` present in `cfg` (a DictConfig or dict); absent ones are skipped."""
    if not OmegaConf.is_config(cfg):
        cfg = OmegaConf.create(cfg)
    for key, rule in rules.items():
        value = OmegaConf.select(cfg, key, default=_ABSENT)
        if value is not _ABSENT:
            check_value(key, value, rule)
