"""mmtorchrl: deep-RL controllers for Brownian micro/nano motors, on TorchRL.

Public names (loaded on first use): `make_env`, `MotorEnv`, `load_policy`, `list_pretrained`,
`ConfigError`.
"""
from mmtorchrl._lazy import lazy_exports
from mmtorchrl.envs.factory import register_resolvers
from mmtorchrl.errors import ConfigError

_EXPORTS = {"make_env": "mmtorchrl.envs.factory", "MotorEnv": "mmtorchrl.envs.motor_env",
            "load_policy": "mmtorchrl.agents.checkpoint", "list_pretrained": "mmtorchrl.names"}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = ["ConfigError", *_EXPORTS]
__version__ = "0.1.0"
register_resolvers()  # ${world_tag:...} in conf/config.yaml's run dirs, also in Hydra's worker processes
