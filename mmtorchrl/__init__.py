"""mmtorchrl: deep-RL controllers for Brownian micro/nano motors, on TorchRL."""
from .factories import make_env
from .physics.motors import ConfigError

__all__ = ["make_env", "ConfigError"]
__version__ = "0.1.0"
