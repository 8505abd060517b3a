"""What a training run shows while it runs: TensorBoard events in <run dir>/tb (train/, eval/, time/
scalars, the config, hparams, the policy map; train.logger.tensorboard), the tqdm progress bar
(train.logger.progress) and the figures drawn into the run dir at the end."""
from __future__ import annotations

import math
import sys
import time

from omegaconf import OmegaConf


class RunLogger:
    """The run's TensorBoard writer, or nothing with train.logger.tensorboard=false."""

    def __init__(self, cfg, run_dir, resumed: bool):
        self.writer = None
        if cfg.train.logger.tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(log_dir=str(run_dir / "tb"))
            if not resumed:
                self.writer.add_text("config", "```\n" + OmegaConf.to_yaml(cfg, resolve=True) + "\n```")

    @property
    def enabled(self) -> bool:
        return self.writer is not None

    def scalars(self, rec: dict, step: int):
        """The numbers of `rec` at `step`, tagged train/<key> unless the key has a namespace (eval/, time/)."""
        if self.writer is None:
            return
        for k, v in rec.items():
            if k == "frames" or not isinstance(v, (int, float)) or (isinstance(v, float) and math.isnan(v)):
                continue
            self.writer.add_scalar(k if "/" in k else f"train/{k}", v, step)

    def figure(self, tag: str, make_figure, step: int):
        """`make_figure()` (a matplotlib figure, drawn only when there is a writer) at `step`."""
        if self.writer is not None:
            self.writer.add_figure(tag, make_figure(), step)

    def finish(self, cfg, summary: dict):
        """The run's hyperparameters with its best and final evaluation success, then close."""
        if self.writer is None:
            return
        hp = {k: v for k, v in _flat(OmegaConf.to_container(cfg, resolve=True)).items()
              if isinstance(v, (int, float, str, bool))}
        best = summary["best_eval_success"]
        self.writer.add_hparams(hp, {"hparam/best_eval_success": float("nan") if best is None else best,
                                     "hparam/final_eval_success": summary.get("final_eval_success", float("nan"))},
                                run_name="hparams")
        self.writer.close()


def run_figures(run_dir, make_policy_map):
    """learning_curve.png (from the run's TensorBoard events, so all of a resumed run) and policy_map.png
    (`make_policy_map()`, the final actor's) in the run dir. A figure that fails to draw costs a warning,
    not the finished run."""
    from mmtorchrl.agents.runlog import learning_curve, save_figure

    try:
        learning_curve(run_dir)
        save_figure(make_policy_map(), run_dir / "policy_map.png")
    except Exception as e:  # noqa: BLE001
        print(f"warning: run figures not drawn ({type(e).__name__}: {e})", file=sys.stderr)


class Progress:
    """tqdm bar over the run's frames (train.logger.progress) with the training episodes' success,
    the curriculum distance, frames per second and the last evaluation's success; a no-op when off."""

    def __init__(self, enabled: bool, total: int, initial: int):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="frame", dynamic_ncols=True, smoothing=0.1)
        self.frames0, self.t0 = initial, time.perf_counter()

    def update(self, n: int, rec: dict, distance: float):
        if self.bar is None:
            return
        self.bar.update(n)
        fps = (rec["frames"] - self.frames0) / (time.perf_counter() - self.t0)
        post = {"succ": f"{rec.get('episode_success', float('nan')):.2f}", "D": f"{distance:.0f}", "fps": f"{fps:.0f}"}
        if "eval/success_rate" in rec:
            post["eval"] = f"{rec['eval/success_rate']:.2f}"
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
