# @package _global_
# Shipped policy mmtorchrl/pretrained/square_translator.pt: translator, square channel (finite), navigation
#   python train.py experiment=square_translator
#   python -m mmtorchrl.ship outputs/experiment/square_translator/<time>/checkpoints/best.pt square_translator --force
defaults:
  - _base       # not _channel: the translator keeps its own 500-step episodes and curriculum
  - override /motor: translator
  - override /world: square_channel
  - override /task: navigation
agent:
  encoder: cnn_small    # as the other channel recipes (conf/experiment/_channel.yaml)
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
  bc_weight: 5.0        # behaviour cloning on the demonstrations (TD3+BC style), as timed_rotor_R5
collector:
  total_frames: 400000
  demo_frames: 100000   # first 100k frames by the geodesic planner's descent rule (+ OU noise 0.1): square
  demo_noise: 0.1       # transport 0.160 vs 0.127 v_max without, first passage 35.3 vs 41.2 tau (docs/RESULTS.md)
