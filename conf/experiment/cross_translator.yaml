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
  bc_weight: 5.0        # behaviour cloning on the demonstrations (TD3+BC style), as timed_rotor_R5
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
collector:
  total_frames: 400000
  demo_frames: 100000   # first 100k frames by baseline:dp (the channel transport DP > 10a ahead of the target,
  demo_baseline: dp     # the planner nearer; + OU noise 0.1; the DP solve takes ~5 min at the start),
  demo_noise: 0.1       # then BC: first passage 51.0 vs 54.3 tau with 50k cone-planner demonstrations, transport
                        # 0.121 vs 0.120 v_max (docs/RESULTS.md#what-it-took)
  demo_baseline_params:  # the planner near the target with the "cone" rule, as in the shipped run (the
    translator_rule: cone  # translator's planner default is "descent" since 2026-12-15, docs/EVALUATION.md)
