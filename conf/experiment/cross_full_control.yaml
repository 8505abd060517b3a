# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_full_control.pt: full_control, cross channel (finite), navigation
#   python train.py experiment=cross_full_control
#   python -m mmtorchrl.ship outputs/experiment/cross_full_control/<time>/checkpoints/best.pt cross_full_control --force
defaults:
  - _channel
  - override /motor: full_control
  - override /world: cross_channel
  - override /task: navigation
collector:
  total_frames: 600000  # 300k (the other channel recipes') gave cross transport 0.700 v_max; 600k gave 0.737
                        # and, with env.seed=1, 0.732 (docs/TRAINING.md)
agent:
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
