"""Train a motor controller: DDPG (or TD3) with prioritized hindsight replay, on TorchRL.

    python train.py                                   # full_control in free space (a few minutes)
    python train.py motor=translator
    python train.py world=square_channel motor=rotor motor.R=5
    python train.py task=timed_arrival
    python train.py -m motor=rotor motor.R=1,3,5 env.lam=0.194,0.434
    python train.py resume=outputs/<run>/<time>             # continue a run as it was launched
    python train.py resume=outputs/<run>/<time> collector.total_frames=600000   # ... and extend it

The run dir (TensorBoard in tb/, checkpoints/last.pt and best.pt) is outputs/<motor>_R<R>_lam<lambda>_<world>_<task>_seed<seed>/<time>.
"""
import os
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode

from mmtorchrl.cli.common import one_line_errors
from mmtorchrl.cli.overrides import check_init_policy, check_overrides, check_run_dir, resume_argv
from mmtorchrl.config_rules import TRAIN_RULES, check_config


def launch_overrides() -> list[str]:
    """This launch's overrides, saved in the run's checkpoints (Hydra's own settings left out)."""
    return [o for o in HydraConfig.get().overrides.task if not o.lstrip("+~").startswith(("resume=", "hydra.", "hydra/"))]


@hydra.main(config_path="conf", config_name="config", version_base=None)
@one_line_errors
def main(cfg):
    os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")  # TorchRL's INFO lines (storage initialised) tell a user nothing
    from mmtorchrl.agents.trainer import (
        train,  # torch and the package load only once the command line is checked
    )
    from mmtorchrl.eval.run_report import lines, report_run, scalars, sweep_line

    reports = []

    def report(summary):  # best.pt on the report's protocol, logged at the last frame (report/ scalars)
        reports.append(report_run(summary, cfg))
        return scalars(reports[0]["figures"])

    summary = train(cfg, run_dir=HydraConfig.get().runtime.output_dir, overrides=launch_overrides(), on_finish=report)
    if reports and HydraConfig.get().mode == RunMode.MULTIRUN:
        print(sweep_line(reports[0]))  # the sweep's table follows at its end (mmtorchrl.cli.sweep)
    elif reports:
        print("\n".join(lines(reports[0])))
    else:
        keys = ("frames", "updates", "episodes", "best_eval_success", "final_eval_success", "run_dir")
        print(" ".join(f"{k}={summary[k]}" for k in keys if k in summary))
    if summary.get("stop_signal"):  # stopped by Ctrl-C / SIGTERM with last.pt saved: exit as that signal would
        if HydraConfig.get().mode == RunMode.MULTIRUN:
            print("the sweep stops here: its later jobs did not run", file=sys.stderr)
        raise SystemExit(128 + int(summary["stop_signal"]))
    return summary.get("final_eval_success")


if __name__ == "__main__":
    composed = check_overrides(os.path.join(os.path.dirname(os.path.abspath(__file__)), "conf"), "config")
    if composed is not None:  # bad numbers answered before torch is imported
        one_line_errors(check_init_policy)(composed)  # before check_config, whose last checks load torch
        one_line_errors(check_config)(composed, TRAIN_RULES)
        from mmtorchrl.eval.splits import held_out_warning

        warning = held_out_warning(composed.get("world"))
        if warning:
            print(warning, file=sys.stderr)
    check_run_dir()  # before Hydra writes .hydra/ into a run dir that is not ours
    sys.argv[1:] = one_line_errors(resume_argv)(sys.argv[1:])  # resume=<run>: the run's own overrides, then these
    main()
