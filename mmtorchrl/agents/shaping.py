"""Potential-based reward shaping of the critic's targets (`agent.shaping`).

Ng, Harada & Russell (1999): replacing the reward r by

    r' = r + gamma * Phi(s') * (1 - terminated) - Phi(s)

for any potential Phi of the state (here: of the pose and the goal) leaves the optimal policies of
the task unchanged; the optimal Q becomes Q' = Q - Phi(s), and since Phi does not depend on the
action, the actor's gradient dQ'/da is dQ/da. What changes is what the critic must learn: with
`distance`, Phi(s) = gamma ** (max(d - threshold, 0) / (v_max t_c)), d the Euclidean distance to the
goal, is the value of a straight run at full speed, so the critic fits only the residual (the
detours, the noise, the walls) instead of the whole discounted arrival time, whose differences
between good actions (a fraction of a control step in a 70-step trip) are far below its error.

The env's reward stays SPEC's (episodes, evaluation and hindsight relabelling are untouched):
only the sampled training batch is shaped, just before the loss reads it. A terminated transition
bootstraps from nothing, so Phi(s') counts as 0 there; a truncated one keeps it (the loss still
bootstraps).
"""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

from mmtorchrl.errors import ConfigError, shown

SHAPINGS = ("none", "distance")


def distance_potential(pose: torch.Tensor, goal: torch.Tensor, gamma: float, step: float,
                       threshold: float) -> torch.Tensor:
    """gamma ** (steps of a straight full-speed run to within `threshold` of `goal`): (..., 1)."""
    d = (pose[..., :2] - goal[..., :2]).norm(dim=-1, keepdim=True)
    return torch.pow(torch.as_tensor(gamma, dtype=d.dtype, device=d.device), (d - threshold).clamp(min=0) / step)


def shaped_reward(reward, terminated, phi, phi_next, gamma: float) -> torch.Tensor:
    """r + gamma * Phi(s') * (1 - terminated) - Phi(s), all (..., 1)."""
    return reward + gamma * phi_next * (~terminated).to(phi.dtype) - phi


class DistanceShaping:
    """Shapes a sampled batch's ("next", "reward") with `distance_potential` (a new tensor: the
    replay storage is not touched)."""

    def __init__(self, gamma: float, step: float, threshold: float):
        self.gamma, self.step, self.threshold = float(gamma), float(step), float(threshold)

    def potential(self, pose, goal):
        return distance_potential(pose, goal, self.gamma, self.step, self.threshold)

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        goal = batch.get("desired_goal")  # the transition's goal (hindsight-relabelled or not), root = next
        phi = self.potential(batch.get("pose"), goal)
        phi_next = self.potential(batch.get(("next", "pose")), goal)
        r = batch.get(("next", "reward"))
        batch.set(("next", "reward"), shaped_reward(r, batch.get(("next", "terminated")), phi, phi_next,
                                                    self.gamma).to(r.dtype))
        return batch


def make_shaping(cfg, env):
    """The `agent.shaping` of the config for `env`, or None ("none", the default)."""
    kind = str(cfg.agent.get("shaping", "none") or "none")
    if kind not in SHAPINGS:
        raise ConfigError(f"agent.shaping: unknown {shown(kind)}; allowed: {', '.join(SHAPINGS)}")
    if kind == "none":
        return None
    if env.task.name != "navigation":
        raise ConfigError(f"agent.shaping: 'distance' is a potential for reaching a target (task=navigation), "
                          f"got task={env.task.name}; allowed here: none")
    return DistanceShaping(float(cfg.agent.gamma), env.params.step_length, env.task.threshold)
