"""The worlds' names, and what counts as a map file: light enough for the command line's checks,
which run before torch is imported."""
from __future__ import annotations

WORLDS = ("free_space", "square_channel", "cross_channel", "random")  # random: generated (world.family, ...)


def is_map_path(world: str) -> bool:
    """Whether a world name names a map file rather than one of WORLDS (what make_obstacle_map loads)."""
    return world.lower().endswith((".png", ".npy")) or any(c in world for c in "/\\.")
