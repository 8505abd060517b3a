# @package _global_
# Shipped policy mmtorchrl/pretrained/square_translator.pt: translator, square channel (finite), navigation
#   python train.py experiment=square_translator
#   python -m mmtorchrl.cli.ship outputs/experiment/square_translator/<time>/checkpoints/best.pt square_translator --force
defaults:
  - _base       # not _channel: the translator keeps its own 500-step episodes and curriculum
  - override /motor: translator
  - override /world: square_channel
  - override /task: navigation
  - override /imitation: dp
agent:
  encoder: cnn_small    # as the other channel recipes (conf/experiment/_channel.yaml)
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
collector:
  total_frames: 400000
imitation:
  frames: 200000        # first 200k frames by baseline:dp (the channel transport DP while the target is > 10a ahead,
                        # the descent planner nearer; + OU noise 0.1), BC weight 20: validation (1000 runs) transport
                        # 0.160 vs 0.152 v_max with 100k descent-planner frames and bc_weight 5; a second seed
                        # (env.seed=1) 0.151: a better shipped policy, not a proven better recipe (docs/RESULTS.md)
  label: false          # BC on the demonstrations only
train:
  eval:
    target_actor: true  # best.pt is the best evaluation of either actor (here the online actor's, at 225k frames)
