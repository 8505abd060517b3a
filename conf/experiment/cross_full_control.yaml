# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_full_control.pt: full_control, cross channel (finite), navigation
#   python train.py experiment=cross_full_control
#   python -m mmtorchrl.ship outputs/experiment/cross_full_control/<time>/checkpoints/best.pt cross_full_control --force   (exports as ship: below)
defaults:
  - _channel
  - override /motor: full_control
  - override /world: cross_channel
  - override /task: navigation
collector:
  total_frames: 400000  # with the demonstrations below; without them 300k gave cross transport 0.700 v_max and
                        # 600k 0.737 (docs/TRAINING.md)
  demo_frames: 200000   # first 200k frames by the geodesic planner (+ OU noise 0.1), then BC (bc_weight 20), since
  demo_noise: 0.1       # 2026-12-16 (session 13): cross transport 0.771 vs 0.761 v_max on a validation run, first passage
                        # 7.44 vs 7.56 tau, against 100k frames and bc_weight 5 (docs/RESULTS.md#what-it-took)
  demo_label: true      # since session 18: then the planner labels the policy's own states (DAgger-style)
replay:
  bc_capacity: 500000   # since session 18: BC draws a full batch of labelled real transitions, not the ~1 in 5 of the
                        # replay batch (validation cross transport 0.787 vs 0.770 v_max with demo_label)
agent:
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
  bc_weight: 20.0       # behaviour cloning on the demonstrations (TD3+BC style), as the channel rotor R=5 recipes
  bc_pretrain_updates: 12000  # since session 18: pure BC on that buffer when the demonstrations are in (validation
                        # 0.793 vs 0.787 without, the planner 0.798; docs/RESULTS.md#what-it-took)
train:
  eval:
    target_actor: true  # best.pt is the best evaluation of either actor (here the online actor's, at 401k frames)
ship:
  actor: online         # of best.pt: validation transport 0.793 (online) vs 0.788 (target) (docs/RESULTS.md#what-it-took)
  mirror: false
