"""Draw a world with motor trajectories to PNG (matplotlib, no screen needed)."""
from __future__ import annotations

import math
import os

import numpy as np

from mmtorchrl.errors import ConfigError


def _np(a):
    if a is None:
        return None
    if hasattr(a, "detach"):
        a = a.detach().cpu().numpy()
    return np.asarray(a, dtype=float)


def draw_world(ax, obstacle_map=None, periodic: bool = False, y_range=None):
    """Obstacle pixels as grey squares centred at (x, y) = (i, j); the channel axis y is drawn
    horizontally, x vertically. A periodic map is tiled over y_range."""
    if obstacle_map is None:
        return
    m = _np(obstacle_map)
    H, W = m.shape
    j0, j1 = 0, W
    if periodic and y_range is not None:
        j0 = int(math.floor((y_range[0] + 0.5) / W)) * W
        j1 = int(math.ceil((y_range[1] + 0.5) / W)) * W
        reps = max(1, (j1 - j0) // W)
        m = np.tile(m, (1, reps))
    ax.imshow(m, cmap="Greys", vmin=0, vmax=1.6, origin="lower", interpolation="nearest",
              extent=[j0 - 0.5, j0 + m.shape[1] - 0.5, -0.5, H - 0.5])


def render_trajectories(path: str, trajectories, obstacle_map=None, periodic: bool = False, targets=None,
                        title: str | None = None, labels=None, threshold: float | None = 1.0, dpi: int = 120):
    """Write a PNG of trajectories (each (T, >=2) x, y[, theta] or an (N, T, >=2) array) in a world.

    In a map, x (across the channel) is vertical and y (along it) horizontal, as in the paper;
    in free space x is horizontal. targets: (K, 2) points drawn as stars with the arrival circle.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trajs = [_np(t) for t in (list(trajectories) if not hasattr(trajectories, "shape") or
                              len(trajectories.shape) == 3 else [trajectories])]
    for t in trajs:
        if t.ndim != 2 or t.shape[1] < 2:
            raise ConfigError(f"render: each trajectory must be (T, >=2), got shape {t.shape}")
    in_map = obstacle_map is not None
    fig, ax = plt.subplots(figsize=(9, 4) if in_map else (6, 6))
    if trajs:
        ys = np.concatenate([t[:, 1] for t in trajs])
        draw_world(ax, obstacle_map, periodic, (ys.min(), ys.max()))
    else:
        draw_world(ax, obstacle_map, periodic)
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(1, len(trajs))))
    for k, t in enumerate(trajs):
        h, v = (t[:, 1], t[:, 0]) if in_map else (t[:, 0], t[:, 1])
        lab = labels[k] if labels is not None and k < len(labels) else None
        ax.plot(h, v, lw=1.0, color=colors[k], label=lab)
        ax.plot(h[0], v[0], "o", ms=4, color=colors[k])
    tg = _np(targets)
    if tg is not None:
        tg = tg.reshape(-1, 2)
        for p in tg:
            h, v = (p[1], p[0]) if in_map else (p[0], p[1])
            ax.plot(h, v, "*", ms=12, color="crimson")
            if threshold:
                ax.add_patch(plt.Circle((h, v), threshold, fill=False, color="crimson", lw=0.8))
    ax.set_aspect("equal")
    ax.set_xlabel("y / a" if in_map else "x / a")
    ax.set_ylabel("x / a" if in_map else "y / a")
    if title:
        ax.set_title(title)
    if labels is not None:
        ax.legend(fontsize=7, loc="best")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
