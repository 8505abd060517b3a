"""Checkpoints (atomic: temporary file, then os.replace) and `load_policy` / `list_pretrained`."""
from __future__ import annotations

import os
import random
from pathlib import Path

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torch import nn

from ..physics.motors import ConfigError
from .networks import Actor, NetConfig

FORMAT = "mmtorchrl-checkpoint-1"
PRETRAINED_DIR = Path(__file__).resolve().parent.parent / "pretrained"


def save_checkpoint(path, payload: dict):
    """torch.save to `path` atomically: a reader never sees a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        torch.save({"format": FORMAT, **payload}, tmp)
        os.replace(tmp, path)
    except BaseException:  # nothing half-written left behind (a full disk, a path that cannot be opened)
        tmp.unlink(missing_ok=True)
        raise


def load_checkpoint(path, map_location="cpu") -> dict:
    """The checkpoint dict; a missing, corrupt or foreign file raises a one-line ConfigError."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoints" / "last.pt" if (path / "checkpoints").is_dir() else path / "last.pt"
    if not path.is_file():
        raise ConfigError(f"checkpoint: no such file {str(path)!r}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a corrupt file
        raise ConfigError(f"checkpoint: {str(path)!r} is corrupt or not a torch file ({type(e).__name__})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise ConfigError(f"checkpoint: {str(path)!r} is not an mmtorchrl checkpoint (expected format {FORMAT})")
    ckpt["path"] = str(path)
    return ckpt


def rng_state(env=None) -> dict:
    state = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    if env is not None:
        state["env"] = env.rng.get_state()
    return state


def set_rng_state(state: dict, env=None):
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    if env is not None and "env" in state:
        env.rng.set_state(state["env"].to(env.rng.get_state().device))


class Policy(TensorDictModule):
    """Deterministic trained actor: `td = policy(td)` writes td["action"] from a MotorEnv tensordict.

    `meta` (motor, R, world, task, W, lam) says what it was trained for; `check_env(env)` verifies
    that an env matches (motor type, sensor size W); every call checks the sensor size and, when the
    tensordict already holds an action, its size (MotorEnv.step refuses an action of another motor's size)."""

    def __init__(self, actor: Actor, net: NetConfig, meta: dict):
        super().__init__(actor, in_keys=net.in_keys, out_keys=["action"])
        self.net = net
        self.meta = dict(meta)

    def check_env(self, env):
        m = getattr(env, "base_env", env)
        if getattr(m, "motor", self.net.motor) != self.net.motor:
            raise ConfigError(f"policy: trained for motor {self.net.motor!r}, env has motor {m.motor!r}")
        if getattr(m, "sensor_size", self.net.sensor_size) != self.net.sensor_size:
            raise ConfigError(f"policy: trained with sensor size W={self.net.sensor_size}, env has W={m.sensor_size}")
        return self

    def forward(self, tensordict, *args, **kwargs):
        if self.net.uses_sensor or "sensor" in tensordict.keys():
            sensor = tensordict.get("sensor", None)
            if sensor is not None and tuple(sensor.shape[-2:]) != (self.net.sensor_size,) * 2:
                raise ConfigError(f"policy: trained with sensor size W={self.net.sensor_size}, "
                                  f"got sensor images of {tuple(sensor.shape[-2:])}")
        old = tensordict.get("action", None)
        if old is not None and old.shape[-1] != self.net.action_dim:
            raise ConfigError(f"policy: trained for motor {self.net.motor!r} (action size {self.net.action_dim}), "
                              f"env actions have size {old.shape[-1]}")
        with torch.no_grad():
            return super().forward(tensordict, *args, **kwargs)


def list_pretrained() -> list:
    """Names of the policies shipped in mmtorchrl/pretrained/ (load them with load_policy(name))."""
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.pt"))


def load_policy(path_or_name, device="cpu", env=None) -> Policy:
    """Deterministic policy from a checkpoint file, a run dir or a shipped name (see list_pretrained()).
    With `env`, also checks that it matches the motor type and sensor size."""
    p = Path(str(path_or_name))
    if not p.exists() and (PRETRAINED_DIR / f"{path_or_name}.pt").is_file():
        p = PRETRAINED_DIR / f"{path_or_name}.pt"
    elif not p.exists():
        names = ", ".join(list_pretrained()) or "none shipped yet"
        raise ConfigError(f"load_policy: {str(path_or_name)!r} is neither a checkpoint file nor a pretrained name "
                          f"({names})")
    ckpt = load_checkpoint(p, map_location=device)
    try:
        net = NetConfig(**ckpt["net"])
        actor = Actor(net)
        actor.load_state_dict(ckpt["actor"])
    except (KeyError, TypeError, RuntimeError) as e:
        raise ConfigError(f"load_policy: {ckpt['path']!r} has no usable actor ({type(e).__name__})") from None
    policy = Policy(actor, net, ckpt.get("meta", {})).to(device).eval()
    for prm in policy.parameters():
        prm.requires_grad_(False)
    if env is not None:
        policy.check_env(env)
    return policy


ACTORS = ("online", "target", "best")
_TARGET_ACTOR = "target_actor_network_params.module."


def target_actor_weights(loss_state: dict) -> dict:
    """The loss's target actor as an actor state dict (keys of `Actor.module`), from a loss state dict
    (DDPG's and TD3's name it the same); {} when it holds none."""
    return {k[len(_TARGET_ACTOR):]: v for k, v in (loss_state or {}).items() if k.startswith(_TARGET_ACTOR)}


def export_policy(src, dest, extra: dict | None = None, actor: str | None = "online",
                  mirror: bool | None = False) -> Path:
    """Write the policy part of checkpoint `src` (actor weights, network config, meta, the resolved
    training config, frame/update counters, best evaluation) to `dest`: a small file that
    load_policy() reads like a checkpoint (this is how mmtorchrl/pretrained/*.pt are made).
    `extra` adds fields (e.g. the experiment name).

    actor="target" exports the loss's target actor (the Polyak average of the online actor's recent
    weights, `agent.tau`) instead of the online one; only a training checkpoint holds it.
    actor="best": the one whose evaluation made this checkpoint best.pt (online unless the run had
    `train.eval.target_actor` on and the target actor won; the checkpoint's `best_actor`).
    mirror=True exports the network as mirror-symmetric (`agent.mirror`): the same weights, each action
    the mean of the actor's on the observation and (mirrored back) on its mirror image.
    actor=None / mirror=None: as the run's config says (its `ship` node, set by a recipe), else online / no.
    The file's "export" field records what was written. An exported file holds one actor only (its
    "export" field says which): re-exporting it (e.g. to add --mirror) keeps that actor, by default too."""
    ck = load_checkpoint(src)
    exported = ck.get("export")  # set in a policy file, absent in a training checkpoint
    stored = (exported or {}).get("actor", "online")  # whose weights ck["actor"] are
    ship = (ck.get("config") or {}).get("ship") or {}
    if actor is None:  # a policy file: the actor it holds; a training checkpoint: the run's ship node
        actor = stored if exported else ship.get("actor", "online")
    mirror = bool(ship.get("mirror", False)) if mirror is None else mirror
    if actor not in ACTORS:
        raise ConfigError(f"export: unknown actor {actor!r}; allowed: {', '.join(ACTORS)}")
    if actor == "best":
        actor = ck.get("best_actor", "online")
    keep = ("meta", "net", "actor", "config", "frames", "updates", "best_success", "best_arrival", "best_actor")
    payload = {k: ck[k] for k in keep if k in ck}
    if actor == "target" and stored != "target":
        weights = target_actor_weights(ck.get("loss"))
        if not weights:
            raise ConfigError(f"export: {ck['path']!r} holds no target actor (a policy file, not a training "
                              "checkpoint); export the online actor or use the run's checkpoints/best.pt")
        payload["actor"] = weights
    elif actor != stored:
        raise ConfigError(f"export: {ck['path']!r} is a policy file holding the {stored} actor only; export "
                          f"actor={stored} or use the run's checkpoints/best.pt for the {actor} actor")
    if mirror:
        payload["net"] = {**payload["net"], "mirror": True}
    payload["export"] = {"actor": actor, "mirror": bool(payload["net"].get("mirror", False))}
    payload["source"] = str(Path(ck["path"]).resolve())
    if ck.get("source"):  # re-exporting an exported file (e.g. with --mirror): keep the training run's path
        payload["source"], payload["reexported_from"] = ck["source"], payload["source"]
    payload.update(extra or {})
    dest = Path(dest)
    save_checkpoint(dest, payload)
    load_policy(dest)  # the exported file must load
    return dest


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
