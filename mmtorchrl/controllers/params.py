"""The classical controllers' tunable parameters (`BaselineParams`, `baseline.*` in evaluate.py), with their range checks."""
from __future__ import annotations

import math
from dataclasses import dataclass

from mmtorchrl.config_rules import check_dataclass

TRANSLATOR_RULES = ("descent", "cone")


@dataclass(frozen=True)
class BaselineParams:
    """Tuned defaults (docs/EVALUATION.md, 'Baseline tuning')."""

    turn_gain: float = 1.0  # fraction of the heading error turned within one control step
    speed_exponent: float = 0.0  # full_control: v' <= cos(heading error)^k (0: full speed whenever it helps)
    cone: float = math.pi / 2  # translator: propel only when |heading error| < cone
    far_distance: float = 20.0  # translator: beyond this distance to go, any forward move helps
    aim_radius: float = 0.5  # translator, nearer: propel only if the heading passes this close ...
    aim_slope: float = 0.6  # ... plus this fraction of the distance to go
    lookahead: int = 5  # planner: waypoint this many pixels down the shortest path
    wall_penalty: float = 0.0  # planner: edge cost x (1 + p * max(0, 3.5 - clearance))
    d_hold: float = 3.5  # timed full_control / translator: wait at this distance from the target
    loiter_margin: float = 2.0  # timed rotor: keep >= 1 + R + margin from the target while waiting
    translator_rule: str = "descent"  # translator in a map: "descent" (below) or "cone" at the planner's waypoint
    pose_grid: float = 0.0  # > 0: the baseline reads its position rounded to this grid (1 = the sensor's pixel); 0: exact

    RULES = {"turn_gain": ">0", "speed_exponent": ">=0", "cone": "(0,pi]", "far_distance": ">=0", "aim_radius": ">=0",
             "aim_slope": ">=0", "lookahead": "int>=1", "wall_penalty": ">=0", "d_hold": ">=0", "loiter_margin": ">=0",
             "translator_rule": TRANSLATOR_RULES, "pose_grid": ">=0"}  # pose_grid 0: exact; else a spacing in a

    def __post_init__(self):
        check_dataclass(self, self.RULES, "baseline")
