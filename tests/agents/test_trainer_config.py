"""The Trainer refuses a bad training setting before any work: one line naming the field, nothing written."""
import os

import pytest
from hydra import compose, initialize_config_dir

from mmtorchrl import ConfigError

CONF = os.path.join(os.path.dirname(__file__), "..", "..", "conf")


def _cfg(*overrides):
    with initialize_config_dir(config_dir=os.path.abspath(CONF), version_base=None):
        return compose(config_name="config", overrides=list(overrides))


@pytest.mark.parametrize("override,field,allowed", [
    ("agent.batch_size=0", "agent.batch_size", "an integer >= 1"),
    ("agent.gamma=2", "agent.gamma", "(0, 1]"),
    ("agent.lr_actor=abc", "agent.lr_actor", "a number > 0"),
    ("collector.total_frames=-5", "collector.total_frames", "an integer >= 1"),
    ("collector.updates_per_batch=1.5", "collector.updates_per_batch", "an integer >= 0"),
    ("replay.beta=1.5", "replay.beta", "[0, 1]"),
    ("train.threads=0", "train.threads", "or null"),
    ("train.curriculum.T_d=-1", "train.curriculum.T_d", "a number > 0"),
    ("agent.mlp_hidden=[64,0]", "agent.mlp_hidden[1]", "an integer >= 1"),
    ("agent.mlp_hidden=[]", "agent.mlp_hidden", "a non-empty list"),
    ("agent.loss_function=huber", "agent.loss_function", "allowed: l2, smooth_l1, l1"),
    ("env.seed=-1", "env.seed", "an integer >= 0"),  # not numpy's "expected non-negative integer" traceback
    ("env.brownian=maybe", "env.brownian", "true or false"),  # a non-empty string is true in Python
    ("world.periodic=yes", "world.periodic", "true or false"),
    ("train.logger.progress=off", "train.logger.progress", "true or false"),
    ("train.eval.target_actor=both", "train.eval.target_actor", "true or false"),
    ("ship.actor=ema", "ship.actor", "allowed: online, target, best"),
    ("train.eval.maps_seed=-3", "train.eval.maps_seed", "an integer >= 0 or null"),
    ("train.eval.maps_seed=10000", "train.eval.maps_seed", "allowed there: null"),  # free space has no maps
])
def test_bad_training_numbers_fail_before_any_work(override, field, allowed, tmp_path):
    from mmtorchrl.agents.trainer import Trainer

    with pytest.raises(ConfigError) as info:
        Trainer(_cfg(override), run_dir=tmp_path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(field + ":") and allowed in msg, msg
    assert not any(tmp_path.iterdir())  # nothing written


@pytest.mark.slow
def test_the_evaluation_set_runs_on_the_maps_of_train_eval_maps_seed():
    """train.eval.maps_seed: best.pt is chosen on other generated maps than the training ones (the generalist
    recipes: the validation split's), one map per evaluation motor in turn, as training spreads its motors."""
    from mmtorchrl.agents.selection import make_selection
    from mmtorchrl.envs.factory import make_env

    opts = ["world=random", "world.maps=2", "world.height=30", "world.width=40", "env.num_envs=2",
            "train.eval.num_episodes=4"]
    for seed in (None, 10000):
        cfg = _cfg(*opts, *([f"train.eval.maps_seed={seed}"] if seed is not None else []))
        env = make_env(cfg)
        eval_env = make_selection(cfg, env, None, 10.0).eval_set.env
        first = 0 if seed is None else seed
        want = [make_env(cfg, world_options=dict(env.world_options, seed=first + k, maps=1)).obstacle_map
                for k in range(2)]
        assert eval_env.obstacle_map.shape[0] == 2 and eval_env.map_index.tolist() == [0, 1, 0, 1]
        for k in range(2):
            assert (eval_env.obstacle_map[k] == want[k]).all()
        assert seed is None or not (eval_env.obstacle_map[0] == env.obstacle_map[0]).all()
