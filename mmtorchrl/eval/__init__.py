"""Evaluation: rendering, protocols, baselines, figures."""
from .render import draw_world, render_trajectories

__all__ = ["draw_world", "render_trajectories"]
