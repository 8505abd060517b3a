"""What `resume=<checkpoint or run dir>` refuses, in one line each: a policy file (no training state),
and a checkpoint of another run (motor, R, lambda, world, task, sensor) or of other networks or loss,
which would otherwise fail with a shape error deep inside tensordict."""
from __future__ import annotations

import math

from mmtorchrl.errors import ConfigError

TRAINING_STATE = ("loss", "opt_actor", "opt_critic", "ou", "curriculum", "rng", "frames")
# meta key -> config field: what the run (and its dir name) is
RUN_FIELDS = {"motor": "motor", "R": "motor.R", "lam": "env.lam", "world": "world", "periodic": "world.periodic",
              "task": "task", "W": "env.sensor_size"}
NET_FIELDS = ("encoder", "target_units", "merge_units", "mlp_hidden", "memory", "memory_units")  # NetConfig fields set by agent.<field>


def _same(a, b) -> bool:
    """Equal, numbers to float rounding (a checkpoint's lam is recomputed from D_t)."""
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def check_resume(ck: dict, path, meta: dict, net: dict, loss: str | None):
    """Refuse (ConfigError) to resume checkpoint `ck` (loaded from `path`) into a run whose env has
    `meta`, whose networks are NetConfig `net` (a dict) and whose loss is `loss` (agent.loss)."""
    missing = [k for k in TRAINING_STATE if k not in ck]
    if missing:
        raise ConfigError(f"resume: {ck['path']!r} is a policy file (shipped or exported), not a training "
                          f"checkpoint: it lacks {', '.join(missing)}; resume from a run's checkpoints/last.pt")
    hint = f"; `python train.py resume={path}` continues it with its own settings"  # its own overrides
    for k, field in RUN_FIELDS.items():
        was, now = ck["meta"].get(k), meta.get(k)
        if was is not None and not _same(was, now):
            raise ConfigError(f"resume: checkpoint trained {field}={was!r}, config has {field}={now!r}{hint}")
    theirs = ck.get("net") or {}
    pairs = [(f"agent.{k}" if k in NET_FIELDS else k, theirs[k], net[k])
             for k in net if k in theirs and k != "channels_last"]  # channels_last: memory layout only
    pairs.append(("agent.loss", ((ck.get("config") or {}).get("agent") or {}).get("loss"), loss))
    for key, was, now in pairs:
        if was is not None and was != now:
            raise ConfigError(f"resume: checkpoint trained {key}={was!r}, config has {key}={now!r}{hint}")
