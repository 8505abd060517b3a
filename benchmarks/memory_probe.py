"""Does a recurrent policy use its memory? Its in-training evaluation (the run's train.eval set: the same
starts, goals, maps and noise) run twice, once as trained and once with the GRU state wiped before every
step, so each action sees only the current observation. Printed: success rate and mean arrival time of
both, and the wiped policy's as a ratio to the policy's.

    python benchmarks/memory_probe.py <run dir | checkpoint | policy file> [--actor best] [-- overrides]

The evaluation set is rebuilt from the checkpoint's own config (train.eval: num_episodes, seed,
maps_seed, distances); Hydra-style `key=value` overrides after `--` change it (e.g.
`train.eval.num_episodes=200`, `world.family=maze`).
"""
from __future__ import annotations

import argparse
import os
import sys

from omegaconf import OmegaConf

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from mmtorchrl.agents.checkpoint import RecurrentPolicy, load_checkpoint, load_policy, policy_checkpoint  # noqa: E402
from mmtorchrl.agents.factories import make_curriculum  # noqa: E402
from mmtorchrl.agents.selection import make_selection  # noqa: E402
from mmtorchrl.cli.common import one_line_main  # noqa: E402
from mmtorchrl.envs.factory import make_env  # noqa: E402
from mmtorchrl.errors import ConfigError  # noqa: E402


def wiped(policy):
    """`policy` with its recurrent state dropped before every step (each step acts as an episode's first)."""
    def act(td):
        return policy(td.exclude("actor_rs"))  # no state: the GRU starts from zeros
    return act


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("policy", help="a run dir, a training checkpoint or a policy file of a recurrent run")
    ap.add_argument("--actor", choices=("online", "target", "best"), default=None)
    ap.add_argument("overrides", nargs="*", help="key=value changes to the checkpoint's config (after --)")
    a = ap.parse_args(argv)
    policy = load_policy(a.policy, actor=a.actor)
    if not isinstance(policy, RecurrentPolicy):
        raise ConfigError(f"memory_probe: {a.policy!r} is a feed-forward policy (agent.memory=none); it has no "
                          f"state to wipe")
    cfg = OmegaConf.create(load_checkpoint(policy_checkpoint(a.policy))["config"])  # the file load_policy read
    cfg.merge_with_dotlist(list(a.overrides))
    env = make_env(cfg)
    eval_set = make_selection(cfg, env, None, make_curriculum(cfg, env).final_distance).eval_set
    if eval_set is None:
        raise ConfigError("train.eval.num_episodes: the probe needs an evaluation set; allowed: an integer >= 1")
    out = {"memory": eval_set.run(policy), "wiped": eval_set.run(wiped(policy))}
    print(f"{a.policy}: {eval_set.env.num_envs} episodes of train.eval (seed {eval_set.seed}, maps_seed "
          f"{cfg.train.eval.get('maps_seed')}), up to {eval_set.max_steps} steps")
    print(f"{'policy':22s} {'success':>8s} {'ratio':>6s} {'arrival/tau':>12s} {'ratio':>6s}")
    ref = out["memory"]
    for name, ev in (("as trained", out["memory"]), ("state wiped each step", out["wiped"])):
        s, t = ev["success_rate"], ev["mean_arrival_time"]
        rs = s / ref["success_rate"] if ref["success_rate"] else float("nan")
        print(f"{name:22s} {s:8.3f} {rs:6.2f} {t:12.2f} {t / ref['mean_arrival_time']:6.2f}")
    return out


if __name__ == "__main__":
    one_line_main(main)
