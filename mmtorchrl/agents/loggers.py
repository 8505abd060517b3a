"""What a training run shows while it runs, through TorchRL's logger interface
(`torchrl.record.loggers.get_logger`, `Logger.log_scalar`, `Logger.log_hparams`): train.logger.backend
tensorboard (events in <run dir>/tb: train/, eval/ and time/ scalars, the config, hparams, the policy
map), csv (<run dir>/csv/scalars/<tag>.csv, one `step,value` line per logged value), wandb or mlflow
(optional extras), or none; the tqdm progress bar (train.logger.progress) and the figures drawn into
the run dir at the end.
"""
from __future__ import annotations

import importlib.util
import math
import os
import sys
import time

from omegaconf import OmegaConf

from mmtorchrl.errors import ConfigError

BACKENDS = ("tensorboard", "csv", "wandb", "mlflow", "none")
FOLDERS = {"tensorboard": "tb", "csv": "csv", "wandb": "wandb", "mlflow": "mlruns"}  # in the run dir
EXTRAS = ("wandb", "mlflow")  # backends whose package is an optional extra of pyproject.toml


def make_logger(cfg, run_dir):
    """TorchRL's logger for train.logger.backend, writing under the run dir; None for none. A backend whose
    package is not installed is a one-line ConfigError naming the extra to install."""
    backend = str(cfg.train.logger.backend)  # one of BACKENDS (config_rules.TRAIN_RULES)
    if backend == "none":
        return None
    if backend in EXTRAS and importlib.util.find_spec(backend) is None:
        raise ConfigError(f"train.logger.backend: {backend} is not installed; install it with "
                          f"`pip install -e \".[{backend}]\"`")
    from torchrl.record.loggers import get_logger

    project = str(cfg.train.logger.project)
    if backend == "wandb":  # offline with WANDB_MODE=offline; runs under <run dir>/wandb
        return get_logger("wandb", str(run_dir), run_dir.name, wandb_kwargs={
            "project": project, "dir": str(run_dir), "config": OmegaConf.to_container(cfg, resolve=True)})
    if backend == "mlflow":  # the run dir's own file store, <run dir>/mlruns, experiment train.logger.project
        os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")  # mlflow 3 refuses a file store without it
        return get_logger("mlflow", str(run_dir / FOLDERS["mlflow"]), project)
    return get_logger(backend, str(run_dir), FOLDERS[backend])


class RunLogger:
    """The run's logger (`make_logger`), or nothing with train.logger.backend=none."""

    def __init__(self, cfg, run_dir, resumed: bool):
        self.backend = str(cfg.train.logger.backend)
        self.logger = make_logger(cfg, run_dir)
        self.tensorboard = self.logger.experiment if self.backend == "tensorboard" else None  # a SummaryWriter
        if self.tensorboard is not None and not resumed:
            self.tensorboard.add_text("config", "```\n" + OmegaConf.to_yaml(cfg, resolve=True) + "\n```")

    @property
    def enabled(self) -> bool:
        return self.logger is not None

    def scalars(self, rec: dict, step: int):
        """The numbers of `rec` at `step`, tagged train/<key> unless the key has a namespace (eval/, time/)."""
        if self.logger is None:
            return
        for k, v in rec.items():
            if k == "frames" or not isinstance(v, (int, float)) or (isinstance(v, float) and math.isnan(v)):
                continue
            self.logger.log_scalar(k if "/" in k else f"train/{k}", v, step)

    def figure(self, tag: str, make_figure, step: int):
        """`make_figure()` (a matplotlib figure, drawn only for TensorBoard) at `step`."""
        if self.tensorboard is not None:
            self.tensorboard.add_figure(tag, make_figure(), step)

    def finish(self, cfg, summary: dict, step: int):
        """The run's hyperparameters (`log_hparams`, the flattened config) and its best and final
        evaluation success (hparam/ scalars at the last frame), then close."""
        if self.logger is None:
            return
        hp = {k: v for k, v in _flat(OmegaConf.to_container(cfg, resolve=True)).items()
              if isinstance(v, (int, float, str, bool))}
        self.logger.log_hparams(hp)
        for name in ("best_eval_success", "final_eval_success"):
            if summary.get(name) is not None:
                self.logger.log_scalar(f"hparam/{name}", summary[name], step)
        self.logger.shutdown()


def run_figures(run_dir, make_policy_map):
    """policy_map.png (`make_policy_map()`, the final actor's) and, with TensorBoard's events (which hold all
    of a resumed run), learning_curve.png in the run dir. A figure that fails to draw costs a warning, not
    the finished run."""
    from mmtorchrl.agents.runlog import learning_curve, save_figure

    try:
        if (run_dir / FOLDERS["tensorboard"]).is_dir():
            learning_curve(run_dir)
        save_figure(make_policy_map(), run_dir / "policy_map.png")
    except Exception as e:  # noqa: BLE001
        print(f"warning: run figures not drawn ({type(e).__name__}: {e})", file=sys.stderr)


class Progress:
    """tqdm bar over the run's frames (train.logger.progress): elapsed and remaining time, the training
    episodes' success, the curriculum distance, frames per second, and the last evaluation's success and
    (free space) transport estimate; a no-op when off."""

    def __init__(self, enabled: bool, total: int, initial: int):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="frame", dynamic_ncols=True, smoothing=0.1)
        self.frames0, self.t0 = initial, time.perf_counter()
        self.last_eval = {}  # the last evaluation's figures, shown until the next one

    def update(self, n: int, rec: dict, distance: float):
        if self.bar is None:
            return
        self.bar.update(n)
        fps = (rec["frames"] - self.frames0) / (time.perf_counter() - self.t0)
        post = {"succ": f"{rec.get('episode_success', float('nan')):.2f}", "D": f"{distance:.0f}", "fps": f"{fps:.0f}"}
        if "eval/success_rate" in rec:
            self.last_eval = {"eval": f"{rec['eval/success_rate']:.2f}"}
            transport = [rec[k] for k in ("eval/transport", "eval_target/transport") if k in rec]
            if transport:  # the better actor's quick free-space transport estimate (v_max)
                self.last_eval["transport"] = f"{max(transport):.3f}"
        post.update(self.last_eval)
        self.bar.set_postfix(post, refresh=False)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "."))
        elif isinstance(v, (list, tuple)):
            out[key] = str(v)
        else:
            out[key] = v
    return out
