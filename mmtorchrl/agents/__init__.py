"""Agents: networks, OU exploration, prioritized replay + hindsight relabelling, DDPG/TD3 losses,
the curriculum, checkpoints and the training loop."""
from .checkpoint import Policy, list_pretrained, load_checkpoint, load_policy, save_checkpoint
from .curriculum import DistanceCurriculum
from .factories import (
    make_actor_critic,
    make_collector,
    make_exploration_policy,
    make_loss,
    make_net_config,
    make_optimizer,
    make_relabeller,
    make_replay_buffer,
    make_train_env,
)
from .hindsight import HindsightRelabeller
from .networks import Actor, Critic, MotorBatchNorm2d, NetConfig

__all__ = ["Actor", "Critic", "MotorBatchNorm2d", "NetConfig", "HindsightRelabeller", "DistanceCurriculum",
           "Policy", "load_policy", "list_pretrained", "load_checkpoint", "save_checkpoint", "make_actor_critic",
           "make_collector", "make_exploration_policy", "make_loss", "make_net_config", "make_optimizer",
           "make_relabeller", "make_replay_buffer", "make_train_env"]
