"""TorchRL's multi-process collector over MotorEnv workers feeds the trainer's hindsight relabeller
(docs/BENCHMARKS.md, 'Very large N'): batches come out as [workers x motors, T]."""
from functools import partial
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from mmtorchrl import make_env
from mmtorchrl.agents.factories import (
    make_actor_critic,
    make_exploration_policy,
    make_net_config,
    make_relabeller,
    make_train_env,
    replay_keys,
)

CONF = str(Path(__file__).resolve().parents[2] / "conf")


def worker_env(cfg, num_envs, seed):
    return make_train_env(make_env(cfg, num_envs=num_envs, seed=seed))


@pytest.mark.slow
def test_multisync_collector_batches_feed_the_relabeller():
    from torchrl.collectors import MultiSyncCollector

    torch.manual_seed(0)
    with initialize_config_dir(config_dir=CONF, version_base=None):
        cfg = compose("config", overrides=["env.max_steps=10"])
    workers, per_worker, T = 2, 4, 20
    probe = make_env(cfg, num_envs=per_worker)
    net = make_net_config(cfg, probe)
    actor, _ = make_actor_critic(net)
    policy, _ = make_exploration_policy(cfg, actor, make_train_env(probe).action_spec)
    collector = MultiSyncCollector([partial(worker_env, cfg, per_worker, 100 + i) for i in range(workers)], policy,
                                   frames_per_batch=workers * per_worker * T, total_frames=workers * per_worker * T,
                                   cat_results=0)
    try:
        batches = list(collector)
    finally:
        collector.shutdown()
    assert len(batches) == 1
    batch = batches[0]
    assert tuple(batch.shape) == (workers * per_worker, T)
    # each row is one motor's consecutive steps: the step counter runs 1..10 twice (max_steps=10)
    steps = batch.get(("next", "step_count")).squeeze(-1)
    assert ((steps[:, 1:] == steps[:, :-1] + 1) | (steps[:, 1:] == 1)).all()
    # different seeds per worker: different Brownian paths
    assert not batch.get("pose")[0].allclose(batch.get("pose")[per_worker])
    flat = make_relabeller(cfg, probe)(batch.select(*replay_keys(net)))
    n_real = int((~flat.get("relabelled").squeeze(-1)).sum())
    # every motor finishes its first episode by step 10, so at least 10 of its 20 steps are complete
    assert workers * per_worker * 10 <= n_real <= workers * per_worker * T
    assert flat.numel() == 5 * n_real  # her_ratio 0.8: 4 relabelled copies per real transition
