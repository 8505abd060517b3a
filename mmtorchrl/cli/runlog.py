"""How fast a training run learned, from its TensorBoard events: `python -m mmtorchrl.cli.runlog`."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from mmtorchrl.agents.runlog import (
    _events,
    eval_history,
    first_reaching,
    learning_curve,
    scalar_table,
    sweep_curves,
    sweep_table,
)
from mmtorchrl.cli.common import checked
from mmtorchrl.errors import ConfigError


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mmtorchrl.cli.runlog", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--first", type=checked("[0,1]"), default=None,
                    help="also print the first evaluation reaching this success (a fraction; one run only)")
    ap.add_argument("--plot", action="store_true", help="(re)draw <run dir>/learning_curve.png (a sweep: "
                    "<sweep dir>/sweep_curves.png)")
    ap.add_argument("--scalar", default=None, help="print this logged TensorBoard scalar by frames instead "
                    "(e.g. train/bc_pretrain_loss)")
    a = ap.parse_args(argv)
    one_run = (Path(a.run_dir) / "tb").is_dir()
    is_run = one_run or (Path(a.run_dir) / "checkpoints").is_dir()  # a sweep dir holds run folders, not checkpoints/
    try:
        if is_run and not one_run:  # a run trained with another train.logger.backend: the run-dir message
            _events(a.run_dir)
        if not one_run and a.first is not None:
            raise ConfigError("--first: for one run dir (a sweep's table has a row per run; give one of its runs)")
        if a.scalar is not None:
            print(scalar_table(a.run_dir, a.scalar))
            return 0
        if a.plot and one_run:
            print(learning_curve(a.run_dir))
        if not one_run and Path(a.run_dir).is_dir():
            print("eval success by frames\n\n" + sweep_table(a.run_dir))
            if a.plot:
                print(sweep_curves(a.run_dir))
            return 0
        hist = eval_history(a.run_dir)
        if not hist:
            raise ConfigError(f"run dir: {a.run_dir} logged no evaluations yet (train.eval.every_frames, or the run "
                              f"has not reached its first one)")
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    timed = any("window_rate" in h for h in hist)
    print("| frames | wall-clock / min | eval success | mean arrival / τ |" + (" in window |\n" if timed else "\n") +
          "|---|---|---|---|" + ("---|" if timed else ""))
    for h in hist:
        print(f"| {h['frames']} | {h['seconds'] / 60:.1f} | {h['success_rate']:.2f} | {h['mean_arrival_time']:.2f} |" +
              (f" {h.get('window_rate', math.nan):.2f} |" if timed else ""))
    if a.first is not None:
        h = first_reaching(hist, a.first)
        print(f"\nfirst evaluation with success >= {a.first:.2f}: " +
              (f"{h['frames']} frames, {h['seconds'] / 60:.1f} min" if h else "none"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
