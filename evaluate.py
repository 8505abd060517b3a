"""Every evaluation protocol and figure of the paper for any controllers, from one command.

    python evaluate.py                                   # experiment=all, the paper's sizes, baselines
    python evaluate.py experiment=free_space policies='[baseline@full_control,outputs/train/run1]'
    python evaluate.py experiment=all evaluate=tiny      # tiny budget (smoke test)

Writes <run dir>/<experiment>/results.json (every figure: n, mean, std, 95% CI per policy),
raw series as CSV, paper-style PNGs (one experiment also a GIF), and TensorBoard images under
<run dir>/tensorboard. Protocols: mmtorchrl/eval/protocols.py; sizes: conf/eval/evaluate/*.yaml.
"""
from __future__ import annotations

import os

import hydra
from omegaconf import DictConfig

from mmtorchrl.cli.common import one_line_errors
from mmtorchrl.cli.overrides import check_evaluate_names, check_overrides
from mmtorchrl.config_rules import EVALUATE_RULES, check_config


@hydra.main(config_path="conf/eval", config_name="evaluate", version_base=None)
@one_line_errors
def main(cfg: DictConfig):
    from mmtorchrl.eval.runner import (
        evaluate,  # torch and the package load only once the command line is checked
    )

    out = hydra.core.hydra_config.HydraConfig.get().runtime.output_dir
    summary = evaluate(cfg, out)
    for name, path in summary.items():
        print(f"{name}: {os.path.relpath(path)}")


if __name__ == "__main__":
    composed = check_overrides(os.path.join(os.path.dirname(os.path.abspath(__file__)), "conf/eval"), "evaluate")
    if composed is not None:  # bad numbers answered before torch is imported
        one_line_errors(check_config)(composed, EVALUATE_RULES)
        one_line_errors(check_evaluate_names)(composed)
    main()
