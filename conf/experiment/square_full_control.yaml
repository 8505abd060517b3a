# @package _global_
# Shipped policy mmtorchrl/pretrained/square_full_control.pt: full_control, square channel (finite), navigation
#   python train.py experiment=square_full_control
#   python -m mmtorchrl.ship outputs/experiment/square_full_control/<time>/checkpoints/best.pt square_full_control --force   (exports as ship: below)
defaults:
  - _channel
  - override /motor: full_control
  - override /world: square_channel
  - override /task: navigation
  - override /agent: td3   # TD3: square transport 0.741 v_max vs 0.681 with DDPG (docs/RESULTS.md)
agent:
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
ship:
  actor: online
  mirror: true          # mirror-symmetric: square transport 0.749 vs 0.737, first passage 6.77 vs 6.84 tau on a
                        # validation run (docs/RESULTS.md#what-it-took)
