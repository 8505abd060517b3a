"""Curriculum of the paper's Eq. 8 with its sign corrected (docs/PHYSICS.md), counted in finished episodes."""
from __future__ import annotations

import math

from mmtorchrl.errors import ConfigError


class DistanceCurriculum:
    """D(k) = S_m (T_e + (T_s - T_e) exp(-k / T_d)): the largest start-target distance drawn at
    reset rises from S_m T_s to S_m T_e as finished episodes k accumulate."""

    def __init__(self, S_m: float, T_s: float = 0.1, T_e: float = 1.0, T_d: float = 5000.0, enabled: bool = True,
                 min_distance: float = 0.0):
        if not (T_s > 0 and T_e > 0 and T_d > 0):
            raise ConfigError(f"train.curriculum: T_s, T_e and T_d must be > 0, got {T_s!r}, {T_e!r}, {T_d!r}")
        self.S_m, self.T_s, self.T_e, self.T_d = float(S_m), float(T_s), float(T_e), float(T_d)
        self.enabled = enabled
        self.min_distance = float(min_distance)
        self.episodes = 0

    @property
    def final_distance(self) -> float:
        """S_m T_e: where the curriculum ends (and where it stays when disabled)."""
        return self.S_m * self.T_e

    def distance(self, k: float | None = None) -> float:
        k = self.episodes if k is None else k
        if not self.enabled:
            return self.final_distance
        d = self.S_m * (self.T_e + (self.T_s - self.T_e) * math.exp(-k / self.T_d))
        return max(d, self.min_distance)

    def advance(self, finished_episodes: int, env=None) -> float:
        """Count finished episodes; set env.max_target_distance; return the new distance."""
        self.episodes += int(finished_episodes)
        d = self.distance()
        if env is not None:
            env.max_target_distance = d
        return d

    def state_dict(self) -> dict:
        return {"episodes": self.episodes}

    def load_state_dict(self, state: dict):
        self.episodes = int(state["episodes"])
