"""mmtorchrl: deep-RL controllers for Brownian micro/nano motors, on TorchRL."""
from .factories import make_env, register_resolvers
from .physics.motors import ConfigError
from .agents.checkpoint import list_pretrained, load_policy

__all__ = ["make_env", "ConfigError"]
__all__ += ["load_policy", "list_pretrained"]
__version__ = "0.1.0"
register_resolvers()  # ${world_tag:...} in conf/config.yaml's run dirs
