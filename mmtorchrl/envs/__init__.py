"""Environments: MotorEnv (TorchRL), tasks/rewards, worlds."""
from .motor_env import DEFAULT_MAX_STEPS, MotorEnv
from .tasks import TASKS, TaskSpec, goal_outcome
from .worlds import WORLDS, make_obstacle_map, sample_start_goal

__all__ = ["MotorEnv", "DEFAULT_MAX_STEPS", "TASKS", "TaskSpec", "goal_outcome", "WORLDS", "make_obstacle_map",
           "sample_start_goal"]
