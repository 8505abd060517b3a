"""NaN checks: a run whose losses or weights turn NaN or infinite stops in one line, and no
checkpoint with them is ever written (each is checked first), so the last one is the last good state."""
from __future__ import annotations

import math
from pathlib import Path

from mmtorchrl.agents.checkpoint import finite_state, load_checkpoint
from mmtorchrl.errors import ConfigError


class NonFiniteError(ConfigError):
    """Training produced a NaN or infinite loss or parameter (e.g. a learning rate far too large)."""


def _frames_of(path) -> str:
    try:
        return str(load_checkpoint(path, mmap=True)["frames"])
    except ConfigError:
        return "?"


def check_finite(modules, losses: dict | None, updates: int, frames: int, run_dir, agent):
    """Raise NonFiniteError when a value of `losses` ({name: float}, those of update `updates` + 1) or a
    parameter or buffer of `modules` is NaN or infinite; the message names the run's last good
    checkpoint (<run_dir>/checkpoints/last.pt) and the learning rates of `agent` (cfg.agent) to lower."""
    bad = {k: v for k, v in (losses or {}).items() if not math.isfinite(v)}
    if not bad and finite_state(*modules):
        return
    what = (", ".join(f"{k} {v}" for k, v in bad.items()) + f" in update {updates + 1}" if bad
            else f"network weights after update {updates}")
    last = Path(run_dir) / "checkpoints" / "last.pt"
    kept = f"checkpoints/last.pt (frame {_frames_of(last)}) is the last good state" if last.exists() else \
        "no checkpoint was written"
    raise NonFiniteError(f"training: non-finite {what} (frame {frames}); stopped, {kept}; lower "
                         f"agent.lr_actor={agent.lr_actor} / agent.lr_critic={agent.lr_critic}")
