"""agent.init_policy: a training's actor starts from the weights of a shipped policy, a policy file or a
run (fine-tuning), its critic afresh; a policy of another network is a one-line error naming the field."""
import pytest
import torch
from helpers import cfg

from mmtorchrl.agents.checkpoint import load_policy
from mmtorchrl.agents.trainer import Trainer, train
from mmtorchrl.errors import ConfigError


def _weights(module):
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def test_the_actor_starts_from_the_policy_and_the_critic_afresh(tmp_path):
    train(cfg("train.logger.backend=none"), run_dir=tmp_path / "a")
    start = load_policy(tmp_path / "a")  # the run's best actor
    fresh = Trainer(cfg("train.logger.backend=none"), run_dir=tmp_path / "b")
    tuned = Trainer(cfg("train.logger.backend=none", f"agent.init_policy={tmp_path / 'a'}"), run_dir=tmp_path / "c")
    want, got = _weights(start.module), _weights(tuned.actor.module)
    assert want.keys() == got.keys() and all(torch.equal(want[k], got[k]) for k in want)
    assert not all(torch.equal(want[k], v) for k, v in _weights(fresh.actor.module).items())  # not by chance
    critic_fresh, critic_tuned = _weights(fresh.critic), _weights(tuned.critic)
    assert all(torch.equal(critic_fresh[k], critic_tuned[k]) for k in critic_fresh)  # same seed, untouched
    target = tuned.loss.target_actor_network_params.flatten_keys(".")  # the loss's target copies the start
    assert all(torch.equal(target[f"module.{k}"], want[k]) for k in want)


def test_a_policy_of_another_network_is_one_line_naming_the_field(tmp_path):
    with pytest.raises(ConfigError) as err:
        Trainer(cfg("train.logger.backend=none", "agent.init_policy=free_translator"), run_dir=tmp_path / "t")
    msg = str(err.value)
    assert msg.startswith("agent.init_policy: 'free_translator' has motor = 'translator', this run's network motor = "
                          "'full_control'") and "\n" not in msg
    with pytest.raises(ConfigError, match=r"^agent.init_policy: 'no_such' is neither a checkpoint file"):
        Trainer(cfg("train.logger.backend=none", "agent.init_policy=no_such"), run_dir=tmp_path / "u")


@pytest.mark.slow
def test_fine_tuning_evaluates_the_starting_policy_first(tmp_path):
    """With agent.init_policy the fixed evaluation set runs at frame 0 on the unmodified start: best.pt is never
    worse on it than the policy the run started from."""
    train(cfg("train.logger.backend=none"), run_dir=tmp_path / "a")
    tuned = Trainer(cfg("train.logger.backend=none", f"agent.init_policy={tmp_path / 'a'}"), run_dir=tmp_path / "c")
    start = tuned.selection.eval_set.run(load_policy(tmp_path / "a", actor="online"))
    out = tuned.run()
    first = tuned.history[0]
    assert first["frames"] == 0 and first["eval/success_rate"] == start["success_rate"]
    assert first["eval/return"] == start["return"]  # the same runs, not only the same count of arrivals
    assert out["best_eval_success"] >= start["success_rate"] and (tmp_path / "c" / "checkpoints" / "best.pt").exists()
    plain = train(cfg("train.logger.backend=none"), run_dir=tmp_path / "b")
    assert plain["history"][0]["frames"] > 0  # a run from scratch has nothing to evaluate at frame 0


def test_during_the_critics_warm_up_only_the_critic_learns(tmp_path):
    """agent.critic_warmup: the first updates leave the actor and its target as they are, train the critic."""
    warm = Trainer(cfg("train.logger.backend=none", "agent.critic_warmup=1000000"), run_dir=tmp_path / "w")
    plain = Trainer(cfg("train.logger.backend=none"), run_dir=tmp_path / "p")
    start_actor, start_critic = _weights(warm.actor.module), _weights(warm.critic)
    start_target = warm.loss.target_actor_network_params.clone()
    warm.run()
    plain.run()
    assert warm.updates == plain.updates > 0
    assert all(torch.equal(start_actor[k], v) for k, v in _weights(warm.actor.module).items())
    assert (warm.loss.target_actor_network_params == start_target).all()
    assert not all(torch.equal(start_critic[k], v) for k, v in _weights(warm.critic).items())
    assert not all(torch.equal(start_actor[k], v) for k, v in _weights(plain.actor.module).items())  # it can fail
    with pytest.raises(ConfigError, match=r"^agent.critic_warmup: "):
        Trainer(cfg("train.logger.backend=none", "agent.critic_warmup=-1"), run_dir=tmp_path / "x")
