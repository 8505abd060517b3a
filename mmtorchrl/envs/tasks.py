"""Tasks and rewards (docs/PHYSICS.md#tasks-and-rewards).

Everything that depends on the goal is one pure function of (pose, desired goal, time):
`goal_outcome`. The env calls it after every step and hindsight relabelling calls it on stored
transitions with a new goal, so relabelled rewards, done flags and local-frame targets can never
drift from what the env would have produced.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from mmtorchrl.config_rules import check_value
from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.physics.sensor import local_target

TASKS = ("navigation", "localization", "timed_arrival")


@dataclass(frozen=True)
class TaskSpec:
    name: str = "navigation"
    threshold: float = 1.0  # arrival radius in a (Euclidean, strict <)
    T_c: float = 5.0  # timed arrival: earliest allowed arrival time in tau
    target_range: float = 30.0  # local target projected onto this radius

    def __post_init__(self):
        if self.name not in TASKS:
            raise ConfigError(f"task: unknown task {shown(self.name)}; allowed: {', '.join(TASKS)}")
        check_value("task.threshold", self.threshold, ">0")  # the arrival radius (a)
        check_value("task.T_c", self.T_c, ">=0")  # the earliest allowed arrival (tau)
        check_value("task.target_range", self.target_range, ">0")
        for key in ("threshold", "T_c", "target_range"):  # 5 from a config is the float 5.0
            object.__setattr__(self, key, float(getattr(self, key)))

    @property
    def terminates_on_arrival(self) -> bool:
        return self.name != "localization"


def goal_outcome(pose: torch.Tensor, desired_goal: torch.Tensor, time: torch.Tensor, task: TaskSpec):
    """Reward, termination and local-frame target for motors at `pose` (..., 3) aiming at
    `desired_goal` (..., 2) at elapsed time `time` (..., 1), all after the step.

    navigation:    reward 1 and terminated when |r - r_T| < threshold, else 0.
    localization:  same reward, never terminated (the motor has to stay).
    timed_arrival: arrival at t >= T_c gives +1, before T_c gives -1; terminated either way.
    Returns (reward (..., 1) float, terminated (..., 1) bool, target (..., 2)).
    """
    dist = (pose[..., :2] - desired_goal).norm(dim=-1, keepdim=True)
    arrived = dist < task.threshold
    if task.name == "timed_arrival":
        on_time = time >= task.T_c - 1e-6
        reward = torch.where(arrived, torch.where(on_time, 1.0, -1.0), 0.0).to(pose.dtype)
    else:
        reward = arrived.to(pose.dtype)
    terminated = arrived if task.terminates_on_arrival else torch.zeros_like(arrived)
    return reward, terminated, local_target(pose, desired_goal, task.target_range)
