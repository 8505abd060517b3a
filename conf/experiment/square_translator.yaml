# @package _global_
# Shipped policy mmtorchrl/pretrained/square_translator.pt: translator, square channel (finite), navigation
#   python train.py experiment=square_translator
#   python -m mmtorchrl.ship outputs/experiment/square_translator/<time>/checkpoints/best.pt square_translator
defaults:
  - _channel
  - override /motor: translator
  - override /world: square_channel
  - override /task: navigation
agent:
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
collector:
  total_frames: 400000
env:
  max_steps: ${motor.max_steps}  # the translator's own 500 steps (SPEC), not the channel recipes' 200
train:
  curriculum:
    T_d: null          # the translator's default (4000 episodes)
