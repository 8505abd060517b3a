"""Agents: networks, OU exploration, prioritized replay + hindsight relabelling, DDPG/TD3 losses,
the curriculum, checkpoints and the training loop."""
from mmtorchrl._lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(["Policy", "RecurrentPolicy", "load_policy", "list_pretrained", "load_checkpoint", "save_checkpoint"],
                    "mmtorchrl.agents.checkpoint"),
    "DistanceCurriculum": "mmtorchrl.agents.curriculum",
    **dict.fromkeys(["make_actor_critic", "make_collector", "make_exploration_policy", "make_loss", "make_net_config",
                     "make_optimizer", "make_relabeller", "make_replay_buffer", "make_train_env"],
                    "mmtorchrl.agents.factories"),
    **dict.fromkeys(["HindsightRelabeller", "SequenceRelabeller"], "mmtorchrl.agents.hindsight"),
    **dict.fromkeys(["Actor", "Critic", "MotorBatchNorm2d", "NetConfig", "recurrent_network", "with_step_init"], "mmtorchrl.agents.networks"),
    "train": "mmtorchrl.agents.trainer",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = list(_EXPORTS)
