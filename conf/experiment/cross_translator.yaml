# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_translator.pt: translator, cross channel (finite), navigation
#   python train.py experiment=cross_translator
#   python -m mmtorchrl.ship outputs/experiment/cross_translator/<time>/checkpoints/best.pt cross_translator
defaults:
  - _base       # not _channel: the translator keeps its own 500-step episodes and curriculum
  - override /motor: translator
  - override /world: cross_channel
  - override /task: navigation
agent:
  encoder: cnn_small    # as the other channel recipes (conf/experiment/_channel.yaml)
  bc_weight: 1.0        # behaviour cloning on the demonstrations (TD3+BC style)
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
collector:
  total_frames: 400000
  demo_baseline_params:  # the planner as it was when this policy was trained (2026-12-14): since 2026-12-15
    translator_rule: cone  # the translator's planner default is "descent" (docs/EVALUATION.md)
  demo_frames: 50000    # first 50k frames by the geodesic planner (+ OU noise 0.3), then BC towards its
                        # actions: cross transport 0.118 vs 0.082 v_max without (docs/RESULTS.md#what-it-took)
