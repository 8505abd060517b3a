"""Run the selected experiments for a config and write results.json per experiment."""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, replace

import torch
from omegaconf import DictConfig, OmegaConf

from mmtorchrl.config_rules import EVALUATE_RULES, check_config
from mmtorchrl.controllers.params import BaselineParams
from mmtorchrl.eval.protocols import Settings, resolve_policies, run_experiment
from mmtorchrl.names import experiment_names
from mmtorchrl.physics.obstacles import set_num_threads


def _clean(x):
    """JSON-safe: NaN/inf -> None, tensors -> lists."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if hasattr(x, "tolist"):
        return _clean(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _headline_scalars(writer, name, figs):
    for fig, per_policy in figs.items():
        for label, s in per_policy.items():
            items = s if isinstance(s, list) else [s]
            for k, item in enumerate(items):
                if isinstance(item, dict) and item.get("mean") is not None:
                    # Fig. 4c: one item per lambda, logged at step 1000 lambda (an integer) so the x axis is lambda
                    step = int(round(1000 * item["lam"])) if "lam" in item else k
                    writer.add_scalar(f"evaluate/{name}/{fig}/{label}", item["mean"], step)


def _given(node) -> dict:
    """The non-null fields of a config node (a DictConfig, a dict or None)."""
    d = OmegaConf.to_container(node) if OmegaConf.is_config(node) else dict(node or {})
    return {k: v for k, v in d.items() if v is not None}


def prepare(cfg: DictConfig):
    """Everything evaluate checks before it writes anything: the settings (config_rules.EVALUATE_RULES),
    the experiments and the policies (checkpoints loaded, baseline names parsed); bad input is one
    ConfigError. Returns (experiment names, policy entries, Settings, baseline params, dp params)."""
    check_config(cfg, EVALUATE_RULES)
    names = experiment_names(OmegaConf.to_container(cfg.experiment) if OmegaConf.is_config(cfg.experiment)
                             else cfg.experiment)
    if "generalisation" in names:
        from mmtorchrl.eval.splits import check_settings

        check_settings(cfg.evaluate.generalisation)
    policies = OmegaConf.to_container(cfg.policies) if OmegaConf.is_config(cfg.policies) else cfg.policies
    bparams = _given(cfg.get("baseline"))  # null: the tuned default
    dparams = _given(cfg.get("dp"))  # null: the task's default table
    entries = resolve_policies(policies, cfg.device, baseline_params=bparams, dp_params=dparams)
    st = Settings(device=str(cfg.device), seed=int(cfg.seed), progress=bool(cfg.progress),
                  backend=str(cfg.get("backend", "auto")), baseline_params=bparams)
    return names, entries, st, bparams, dparams


def evaluate(cfg: DictConfig, out_dir: str) -> dict:
    """Run cfg.experiment (one name, a list, or 'all') for cfg.policies; returns {experiment: json path}."""
    names, entries, st, bparams, dparams = prepare(cfg)
    if cfg.get("threads"):
        set_num_threads(int(cfg.threads))
    writer = None
    if cfg.get("tensorboard", True):
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(os.path.join(out_dir, "tensorboard"))
    written = {}
    try:
        for name in names:
            exp_dir = os.path.join(out_dir, name)
            figs = run_experiment(name, entries, cfg.evaluate[name], st, exp_dir, writer)
            doc = dict(experiment=name, seed=st.seed, device=st.device, torch=torch.__version__,
                       policies=[dict(label=e.label, spec=e.spec, meta=e.meta) for e in entries],
                       baseline_params=asdict(replace(BaselineParams(), **bparams)),
                       dp_params=dparams,
                       protocol=OmegaConf.to_container(cfg.evaluate[name], resolve=True), figures=figs)
            path = os.path.join(exp_dir, "results.json")
            with open(path, "w") as f:
                json.dump(_clean(doc), f, indent=1)
            written[name] = path
            if writer is not None:
                _headline_scalars(writer, name, figs)
                writer.flush()
    finally:
        if writer is not None:
            writer.close()
    return written
