"""Environments: MotorEnv (TorchRL specs wired to the physics kernels), tasks and rewards, worlds,
`make_env` from the Hydra config, the gymnasium wrapper and rollouts."""
from mmtorchrl._lazy import lazy_exports

_EXPORTS = {"MotorEnv": "mmtorchrl.envs.motor_env", "DEFAULT_MAX_STEPS": "mmtorchrl.envs.motor_env",
            "TASKS": "mmtorchrl.envs.tasks", "TaskSpec": "mmtorchrl.envs.tasks", "goal_outcome": "mmtorchrl.envs.tasks",
            "WORLDS": "mmtorchrl.envs.worlds", "make_obstacle_map": "mmtorchrl.envs.worlds",
            "sample_start_goal": "mmtorchrl.envs.worlds", "make_env": "mmtorchrl.envs.factory",
            "rollout": "mmtorchrl.envs.rollout", "start_state": "mmtorchrl.envs.rollout"}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = list(_EXPORTS)
