"""Evaluation: rendering, protocols, baselines, figures."""
from .baselines import BaselineParams, BaselinePolicy, GeodesicPlanner, make_baseline, parse_baseline
from .render import draw_world, render_trajectories

__all__ = ["BaselineParams", "BaselinePolicy", "GeodesicPlanner", "draw_world", "make_baseline", "parse_baseline",
           "render_trajectories"]
