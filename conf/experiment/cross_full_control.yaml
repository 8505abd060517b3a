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
  demo_frames: 100000   # first 100k frames by the geodesic planner (+ OU noise 0.1), then BC, since 2026-12-16:
  demo_noise: 0.1       # cross transport 0.745 vs 0.736 v_max (600k frames without), first passage 7.64 vs 7.62 tau (online actors);
                        # seeds 1, 2: 0.769, 0.728 (docs/RESULTS.md#what-it-took)
agent:
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
  bc_weight: 5.0        # behaviour cloning on the demonstrations (TD3+BC style), as cross_rotor_R5
ship:
  actor: target         # the Polyak-averaged target actor: cross transport 0.761 vs 0.742 (online) on a validation run,
                        # first passage 7.56 vs 7.65 tau; mirror-symmetric 0.756 (docs/RESULTS.md#what-it-took)
  mirror: false
