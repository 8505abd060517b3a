# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_translator.pt: translator, cross channel (finite), navigation
#   python train.py experiment=cross_translator
#   python -m mmtorchrl.cli.ship outputs/experiment/cross_translator/<time>/checkpoints/best.pt cross_translator --force
defaults:
  - _base       # not _channel: the translator keeps its own 500-step episodes and curriculum
  - override /motor: translator
  - override /world: cross_channel
  - override /task: navigation
  - override /imitation: planner
agent:
  encoder: cnn_small    # as the other channel recipes (conf/experiment/_channel.yaml)
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
collector:
  total_frames: 400000
imitation:
  frames: 100000        # first 100k frames by the geodesic planner's descent rule (+ OU noise 0.1), then BC:
                        # cross transport 0.128 vs 0.120 v_max with 50k cone-planner demonstrations, first
                        # passage 46.9 vs 54.3 tau (docs/TRAINING.md)
  demonstrator_params:
    translator_rule: descent  # the default; explicit, as in the shipped run's config
  label: false          # BC on the demonstrations only
  bc_weight: 5.0        # behaviour cloning on the demonstrations (TD3+BC style)
