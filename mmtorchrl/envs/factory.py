"""Factories that build package objects from the Hydra config."""
from __future__ import annotations

from mmtorchrl.envs.world_names import is_map_path
from mmtorchrl.errors import ConfigError


def _get(cfg, path: str, default=...):
    node = cfg
    for part in path.split("."):
        try:
            node = node[part]
        except Exception:
            if default is not ...:
                return default
            hint = " (world=map needs the map file: world.name=path/to/map.png or .npy)" if path == "world.name" else \
                f" (set it: {path}=...)"
            raise ConfigError(f"{path}: missing from the config{hint}") from None
    return node


def world_tag(name) -> str:
    """A world's name as a run folder shows it: the name itself (free_space, square_channel, ...), or
    for a map file `map_<its stem>` (`world.name=maps/maze.png` -> map_maze), never a path. The Hydra
    resolver `${world_tag:${world.name}}` of conf/config.yaml's run dirs."""
    import re

    name = str(name)
    if is_map_path(name):
        stem = re.split(r"[\\/]", name.rstrip("/\\"))[-1]  # either separator, whatever this OS uses
        return "map_" + (stem.rsplit(".", 1)[0] if "." in stem else stem)
    return name


def register_resolvers() -> None:
    """The OmegaConf resolvers conf/ uses (once per process; importing mmtorchrl calls it, so
    Hydra's launchers' worker processes have them too)."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver("world_tag"):
        OmegaConf.register_new_resolver("world_tag", world_tag)


def make_env(cfg, **overrides):
    """MotorEnv from the composed config (groups motor, world, task and the env node).

    `overrides` replace MotorEnv keyword arguments (e.g. num_envs=1 for an evaluation env).
    """
    from mmtorchrl.envs import MotorEnv

    kw = dict(
        motor=_get(cfg, "motor.name"),
        R=_get(cfg, "motor.R", None),
        world=_get(cfg, "world.name"),
        periodic=_get(cfg, "world.periodic", False),  # MotorEnv checks it is a bool ("yes" is not)
        task=_get(cfg, "task.name"),
        threshold=_get(cfg, "task.threshold", 1.0),
        T_c=_get(cfg, "task.T_c", 5.0),
        num_envs=_get(cfg, "env.num_envs", 1),
        lam=_get(cfg, "env.lam", None),
        brownian=_get(cfg, "env.brownian", True),
        translational_noise=_get(cfg, "env.translational_noise", None),
        rotational_noise=_get(cfg, "env.rotational_noise", None),
        max_steps=_get(cfg, "env.max_steps", _get(cfg, "motor.max_steps", 100)),
        sensor_size=_get(cfg, "env.sensor_size", 30),
        device=_get(cfg, "env.device", "cpu"),
        seed=_get(cfg, "env.seed", 0),
        backend=_get(cfg, "env.backend", "auto"),
        min_target_distance=_get(cfg, "env.min_target_distance", None),
    )
    world = _get(cfg, "world", None)
    if kw["world"] == "random" and world is not None:  # a generated world's settings: the world node's other keys
        from omegaconf import OmegaConf

        node = OmegaConf.to_container(world, resolve=True) if OmegaConf.is_config(world) else dict(world)
        kw["world_options"] = {k: v for k, v in node.items() if k not in ("name", "periodic")}
    kw.update(overrides)
    return MotorEnv(**kw)
