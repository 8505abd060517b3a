"""Checkpoints and `load_policy` / `list_pretrained`.

A checkpoint is a dict of tensors and plain Python values (numbers, strings, lists, dicts), written
atomically (temporary file, fsync, then os.replace) and read with `torch.load(weights_only=True)`:
loading a file never runs code from it. State that torch would otherwise pickle as objects (numpy's
generator state, TorchRL's segment trees of prioritized replay) is stored as tensors and rebuilt on load.
"""
from __future__ import annotations

import os
import pickle
import random
import zipfile
from pathlib import Path

import numpy as np
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential

from mmtorchrl.agents.networks import Actor, NetConfig, StepInit, recurrent_network
from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.names import PRETRAINED_DIR, list_pretrained, path_exists

FORMAT = "mmtorchrl-checkpoint-1"

# numpy arrays, as older checkpoints stored numpy's generator state: rebuilt by the restricted unpickler
# from data only (an object array's items go through the same restricted unpickler)
_NUMPY_ARRAY_GLOBALS = [np._core.multiarray._reconstruct, np.ndarray, np.dtype, np.dtypes.UInt32DType]
# what older training checkpoints pickled as objects: their replay buffer's segment trees
_LEGACY_GLOBALS = ("torchrl._torchrl.",)


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


def remove_stale_temporaries(folder) -> list:
    """Delete the temporary files of interrupted checkpoint writes (`.<name>.tmp<pid>`, left by a
    process killed while writing) in `folder`, except this process's own; returns what went."""
    gone = []
    for f in Path(folder).glob(".*.pt.tmp*"):
        if f.name.endswith(f".tmp{os.getpid()}"):
            continue
        f.unlink(missing_ok=True)
        gone.append(f)
    return gone


def save_checkpoint(path, payload: dict):
    """torch.save to `path` atomically: a reader (or a process killed meanwhile) never sees a
    half-written file, and the file that was there stays intact when writing fails. A failure
    (a full disk, an unwritable folder) is a one-line ConfigError."""
    path = Path(path)
    tmp = _tmp_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(path.parent)
        with open(tmp, "wb") as f:
            torch.save({"format": FORMAT, **payload}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except OSError as e:
        _discard(tmp)
        raise ConfigError(f"checkpoint: cannot write {str(path)!r} ({e.strerror or type(e).__name__}); "
                          f"the checkpoint that was there is unchanged") from None
    except BaseException:  # nothing half-written left behind
        _discard(tmp)
        raise


def _discard(tmp: Path):
    try:
        tmp.unlink(missing_ok=True)
    except OSError:  # its folder is not there, or not a folder: nothing was written
        pass


def _fsync_dir(folder: Path):
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _resolve(path) -> Path:
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoints" / "last.pt" if (path / "checkpoints").is_dir() else path / "last.pt"
    if not path.is_file():
        raise ConfigError(f"checkpoint: no such file {str(path)!r}")
    return path


def _unsafe_globals(path: Path) -> list:
    """The globals a pickle in `path` would import (read without unpickling), or [] if unreadable."""
    try:
        return list(torch.serialization.get_unsafe_globals_in_checkpoint(str(path)))
    except Exception:  # noqa: BLE001 - not a zip checkpoint: the caller reports it as corrupt
        return []


def _refusal(path: Path, error: Exception) -> ConfigError:
    """The one-line refusal of a file that cannot be read as tensors and plain values."""
    names = [g for g in _unsafe_globals(path) if g not in {f"{o.__module__}.{o.__qualname__}" for o in
                                                           _NUMPY_ARRAY_GLOBALS}]
    if names and all(n.startswith(_LEGACY_GLOBALS) for n in names):
        return ConfigError(f"checkpoint: {str(path)!r} stores its replay buffer as pickled TorchRL objects, "
                           f"which mmtorchrl does not unpickle; if you trust the file, convert it once with "
                           f"`python -m mmtorchrl.cli.convert {path} --trust`")
    if names:
        return ConfigError(f"checkpoint: {str(path)!r} refused: loading it would unpickle {', '.join(names[:3])}"
                           f"{', ...' if len(names) > 3 else ''}; mmtorchrl loads only tensors and plain values "
                           f"(nothing from the file is run)")
    return ConfigError(f"checkpoint: {str(path)!r} is empty, truncated or not a torch file ({type(error).__name__})")


def read_checkpoint(path, map_location="cpu", mmap: bool = False) -> dict:
    """torch.load(weights_only=True) of a checkpoint file, whatever it holds; a file that is missing,
    corrupt or would need unpickling of anything but tensors and plain values raises one ConfigError."""
    path = _resolve(path)
    try:
        with torch.serialization.safe_globals(_NUMPY_ARRAY_GLOBALS):
            return torch.load(path, map_location=map_location, weights_only=True, mmap=mmap)
    except pickle.UnpicklingError as e:
        raise _refusal(path, e) from None
    except (RuntimeError, EOFError, ValueError, OSError, zipfile.BadZipFile, KeyError, AttributeError,
            IndexError, TypeError, UnicodeDecodeError) as e:
        raise ConfigError(f"checkpoint: {str(path)!r} is empty, truncated or not a torch file "
                          f"({type(e).__name__})") from None


def load_checkpoint(path, map_location="cpu", mmap: bool = False) -> dict:
    """The checkpoint dict; a missing, corrupt, foreign or unsafe file raises a one-line ConfigError.
    Loading never executes code from the file (`read_checkpoint`)."""
    ckpt = read_checkpoint(path, map_location, mmap)
    path = _resolve(path)
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise ConfigError(f"checkpoint: {str(path)!r} is not an mmtorchrl checkpoint (expected format {FORMAT})")
    ckpt["path"] = str(path)
    return ckpt


def rng_state(env=None) -> dict:
    """Every random stream training draws from, as tensors and plain values."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    state = {"torch": torch.get_rng_state(),
             "numpy": {"kind": str(kind), "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                       "has_gauss": int(has_gauss), "cached_gaussian": float(cached)},
             "python": random.getstate()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    if env is not None:
        state["env"] = env.rng.get_state()
    return state


def set_rng_state(state: dict, env=None):
    torch.set_rng_state(state["torch"])
    npst = state["numpy"]
    if isinstance(npst, dict):
        np.random.set_state((npst["kind"], npst["keys"].numpy().astype(np.uint32), npst["pos"], npst["has_gauss"],
                             npst["cached_gaussian"]))
    else:  # an older checkpoint's numpy tuple
        np.random.set_state(tuple(npst))
    random.setstate(_as_tuples(state["python"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    if env is not None and "env" in state:
        env.rng.set_state(state["env"].to(env.rng.get_state().device))


def _as_tuples(x):
    return tuple(_as_tuples(v) for v in x) if isinstance(x, (list, tuple)) else x


_TREES = ("_sum_tree", "_min_tree")


def replay_state(replay) -> dict:
    """`replay.state_dict()` with a prioritized sampler's segment trees as their leaf values (tensors)."""
    state = replay.state_dict()
    sampler = state.get("_sampler")
    if isinstance(sampler, dict) and all(k in sampler for k in _TREES):
        n = replay._sampler._max_capacity
        sampler = dict(sampler)
        for k in _TREES:
            sampler[k] = getattr(replay._sampler, k)[torch.arange(n)].clone()
        state["_sampler"] = sampler
    return state


def load_replay_state(replay, state: dict):
    """Inverse of `replay_state`: the sampler's segment trees refilled with the stored leaves (every
    inner node is a function of the leaves, so the trees are the saved ones exactly)."""
    sampler = state.get("_sampler")
    if not (isinstance(sampler, dict) and all(isinstance(sampler.get(k), torch.Tensor) for k in _TREES)):
        replay.load_state_dict(state)
        return
    s = replay._sampler
    leaves = {k: sampler[k] for k in _TREES}
    replay.load_state_dict({**state, "_sampler": {**sampler, **{k: getattr(s, k) for k in _TREES}}})
    idx = torch.arange(s._max_capacity)
    if leaves["_sum_tree"].numel() < idx.numel():  # (a tree rounds its size up to a power of 2: more is fine)
        raise ConfigError(f"resume: the checkpoint's replay holds {leaves['_sum_tree'].numel()} priorities, "
                          f"replay.capacity is {s._max_capacity}; resume with the run's replay.capacity")
    for k in _TREES:
        getattr(s, k)[idx] = leaves[k][: idx.numel()]


def finite_state(*modules) -> bool:
    """Whether every parameter and buffer of `modules` is finite (no NaN / inf)."""
    for m in modules:
        for t in list(m.parameters()) + list(m.buffers()):
            if t.is_floating_point() and not bool(torch.isfinite(t).all()):
                return False
    return True


class _LoadedPolicy:
    """What every loaded policy does beside its module: check an env (`check_env`) and each call's inputs,
    and act without building a graph."""

    def forward(self, tensordict, *args, **kwargs):
        self._check_inputs(tensordict)
        with torch.no_grad():
            return super().forward(tensordict, *args, **kwargs)

    def check_env(self, env):
        m = getattr(env, "base_env", env)
        if getattr(m, "motor", self.net.motor) != self.net.motor:
            raise ConfigError(f"policy: trained for motor {self.net.motor!r}, env has motor {m.motor!r}")
        if getattr(m, "sensor_size", self.net.sensor_size) != self.net.sensor_size:
            raise ConfigError(f"policy: trained with sensor size W={self.net.sensor_size}, env has W={m.sensor_size}")
        return self

    def _check_inputs(self, tensordict):
        if self.net.uses_sensor or "sensor" in tensordict.keys():
            sensor = tensordict.get("sensor", None)
            if sensor is not None and tuple(sensor.shape[-2:]) != (self.net.sensor_size,) * 2:
                raise ConfigError(f"policy: trained with sensor size W={self.net.sensor_size}, "
                                  f"got sensor images of {tuple(sensor.shape[-2:])}")
        old = tensordict.get("action", None)
        if old is not None and old.shape[-1] != self.net.action_dim:
            raise ConfigError(f"policy: trained for motor {self.net.motor!r} (action size {self.net.action_dim}), "
                              f"env actions have size {old.shape[-1]}")


class Policy(_LoadedPolicy, TensorDictModule):
    """Deterministic trained actor: `td = policy(td)` writes td["action"] from a MotorEnv tensordict.

    `meta` (motor, R, world, task, W, lam) says what it was trained for; `check_env(env)` verifies
    that an env matches (motor type, sensor size W); every call checks the sensor size and, when the
    tensordict already holds an action, its size (MotorEnv.step refuses an action of another motor's size)."""

    def __init__(self, actor: Actor, net: NetConfig, meta: dict):
        super().__init__(actor, in_keys=net.in_keys, out_keys=["action"])
        self.net = net
        self.meta = dict(meta)


class RecurrentPolicy(_LoadedPolicy, TensorDictSequential):
    """A trained recurrent actor (agent.memory=gru) as a policy, with Policy's checks. Its state rides in
    the tensordict: each call reads "actor_rs" (zero at an episode's first step: "is_init" =
    step_count == 0) and writes ("next", "actor_rs"), which env.step keeps and step_mdp brings to the
    root, so a plain `td = step_mdp(env.step(policy(td)))` loop (mmtorchrl.envs.rollout) carries it.
    `.module[1]` is the training actor's TensorDictSequential (features, GRU, head)."""

    def __init__(self, actor: TensorDictSequential, net: NetConfig, meta: dict):
        super().__init__(StepInit(), actor)
        self.net = net
        self.meta = dict(meta)


def policy_checkpoint(path_or_name) -> Path:
    """What load_policy reads for `path_or_name`: a checkpoint file, a run dir (its checkpoints/best.pt; a run
    without one: its dir, which load_checkpoint reads as its last.pt) or a shipped name's file."""
    p = Path(str(path_or_name))
    if not path_exists(p) and str(path_or_name) in list_pretrained():  # as names.check_policy_spec looks it up
        return PRETRAINED_DIR / f"{path_or_name}.pt"
    if not path_exists(p):
        names = ", ".join(list_pretrained()) or "none shipped yet"
        raise ConfigError(f"load_policy: {shown(str(path_or_name), 80)} is neither a checkpoint file nor a pretrained "
                          f"name ({names})")
    if p.is_dir() and (p / "checkpoints" / "best.pt").is_file():  # a run: its best evaluation, not its latest
        return p / "checkpoints" / "best.pt"
    return p


def load_policy(path_or_name, device="cpu", env=None, actor: str | None = None) -> Policy:
    """Deterministic policy from a checkpoint file, a run dir (its checkpoints/best.pt, else last.pt) or
    a shipped name (see list_pretrained()). With `env`, also checks that it matches the motor type and
    sensor size. `actor` (training checkpoints): online, target (the loss's Polyak-averaged actor) or
    best (the one whose evaluation made the checkpoint best.pt, `train.eval.target_actor`); default: best
    for a best.pt, online otherwise. A policy file holds one actor, which it loads."""
    if actor is not None and actor not in ACTORS:
        raise ConfigError(f"load_policy: unknown actor {actor!r}; allowed: {', '.join(ACTORS)}")
    p = policy_checkpoint(path_or_name)
    ckpt = load_checkpoint(p, map_location=device)
    try:
        net = NetConfig(**ckpt["net"])
        module = recurrent_network(net, "actor") if net.recurrent else Actor(net)
        weights = _actor_weights(ckpt, actor or ("best" if p.name == "best.pt" else "online"))
        (module.module if net.recurrent else module).load_state_dict(weights)
    except (KeyError, TypeError, RuntimeError) as e:
        raise ConfigError(f"load_policy: {ckpt['path']!r} has no usable actor ({type(e).__name__})") from None
    wrap = RecurrentPolicy if net.recurrent else Policy
    policy = wrap(module, net, ckpt.get("meta", {})).to(device).eval()
    for prm in policy.parameters():
        prm.requires_grad_(False)
    if env is not None:
        policy.check_env(env)
    return policy


def init_actor(actor: TensorDictModule, net: NetConfig, spec) -> None:
    """agent.init_policy: start `actor` from the weights of a shipped policy, a policy or checkpoint file
    or a run (load_policy's `path_or_name`; a run or best.pt gives its best actor), e.g. to fine-tune a
    channel policy on a map of one's own. The networks must be the same (motor, sensor size, encoder and
    sizes, inputs); a mirror-symmetric policy's weights start an ordinary actor, and the memory layout
    (channels_last) does not matter. The critic and the optimisers start afresh."""
    try:
        policy = load_policy(spec)
    except ConfigError as exc:
        raise ConfigError(f"agent.init_policy: {str(exc).removeprefix('load_policy: ')}") from None
    theirs, ours = policy.net.to_dict(), net.to_dict()
    differ = [k for k in ours if k not in ("mirror", "channels_last") and theirs.get(k) != ours[k]]
    if differ:
        k = differ[0]
        raise ConfigError(f"agent.init_policy: {str(spec)!r} has {k} = {theirs.get(k)!r}, this run's network "
                          f"{k} = {ours[k]!r}" + (f" (and {', '.join(differ[1:])})" if differ[1:] else "")
                          + "; set this run's to match, or train from scratch (agent.init_policy=null)")
    with torch.no_grad():
        actor.module.load_state_dict(policy_weights(policy))


def policy_weights(policy) -> dict:
    """A loaded policy's actor weights, keyed as the training actor's `actor.module.state_dict()`."""
    return (policy.module[1].module if isinstance(policy, RecurrentPolicy) else policy.module).state_dict()


ACTORS = ("online", "target", "best")
_TARGET_ACTOR = "target_actor_network_params.module."


def _actor_weights(ckpt: dict, actor: str) -> dict:
    """The state dict of `actor` (ACTORS) in a checkpoint. A policy file holds one actor: its own for
    online (the default) and best; target only if that is the one it holds."""
    exported = ckpt.get("export")
    if exported:
        stored = exported.get("actor", "online")
        if actor in ("online", "best", stored):
            return ckpt["actor"]
        raise ConfigError(f"load_policy: {ckpt['path']!r} is a policy file holding the {stored} actor only; "
                          f"use actor=online or the run's checkpoints/best.pt")
    if actor == "best":
        actor = ckpt.get("best_actor", "online")
    if actor == "online":
        return ckpt["actor"]
    weights = target_actor_weights(ckpt.get("loss"))
    if not weights:
        raise ConfigError(f"load_policy: {ckpt['path']!r} holds no target actor")
    return weights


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
    mirror=True exports the network as mirror-symmetric (NetConfig.mirror): the same weights, each action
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
        if (payload["net"].get("memory") or "none") != "none":
            raise ConfigError(f"export: mirror: {ck['path']!r} holds a recurrent actor (memory="
                              f"{payload['net']['memory']}), which has no mirror-symmetric form; allowed: no --mirror")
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


def reused_run_dir(where, key: str = "hydra.run.dir") -> str:
    """The one-line refusal of a fresh run into a dir that holds checkpoints (this module's check
    before Hydra starts, and the Trainer's for runs built without train.py)."""
    return (f"{key}: {str(where)!r} already holds a run's checkpoints; resume={where} continues that run, "
            f"or choose another {key}")
