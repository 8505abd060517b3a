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
  bc_weight: 20.0       # behaviour cloning on the demonstrations below (TD3+BC style), as cross_full_control
collector:
  total_frames: 400000
  demo_frames: 200000   # first 200k frames by the geodesic planner (+ OU noise 0.1), since 2026-12-16 (session 13):
  demo_noise: 0.1       # validation transport 0.764 vs 0.749 v_max (the 300k TD3 policy before), first passage 6.68 vs 6.77 tau
train:
  eval:
    target_actor: true  # best.pt is the best evaluation of either actor (here the target actor's, at 201k frames)
ship:
  actor: online         # of best.pt, mirror-symmetric: validation 0.764 (online, mirror), 0.763 (online), 0.761 (target,
  mirror: true          # mirror), 0.759 (target) v_max (docs/RESULTS.md#what-it-took)
