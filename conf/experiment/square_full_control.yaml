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
  bc_pretrain_updates: 12000  # since session 20: pure BC on BC's own buffer when the demonstrations are in, and the run
                        # stops there (total_frames below): validation 0.769 vs 0.764 v_max, the planner 0.769
                        # (docs/RESULTS.md#what-it-took)
replay:
  bc_capacity: 500000   # since session 20: BC draws a full batch of labelled real transitions (the demonstrations)
collector:
  total_frames: 200960  # since session 20: the 200k demonstrations (157 batches of 1280) and nothing after: the same run
                        # to 400k moved best.pt to later, noisier-ranked evaluations worth 0.761-0.766 (session 19)
  demo_frames: 200000   # first 200k frames by the geodesic planner (+ OU noise 0.1), since 2026-12-16 (session 13):
  demo_noise: 0.1       # validation transport 0.764 vs 0.749 v_max (the 300k TD3 policy before), first passage 6.68 vs 6.77 tau
train:
  eval:
    target_actor: true  # best.pt is the best evaluation of either actor (here the last, right after the pretraining,
                        # where both are the same)
ship:
  actor: online         # of best.pt, mirror-symmetric: validation 0.769 (mirror) vs 0.768 v_max (docs/RESULTS.md#what-it-took)
  mirror: true
