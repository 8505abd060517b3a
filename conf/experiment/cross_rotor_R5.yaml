# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_rotor_R5.pt: rotor R=5, cross channel (finite), navigation
#   python train.py experiment=cross_rotor_R5
#   python -m mmtorchrl.ship outputs/experiment/cross_rotor_R5/<time>/checkpoints/best.pt cross_rotor_R5 --force
defaults:
  - _channel
  - override /motor: rotor
  - override /world: cross_channel
  - override /task: navigation
motor:
  R: 5.0
agent:
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
  bc_weight: 20.0       # behaviour cloning on the demonstrations (TD3+BC style); 20 and 200k frames since 2026-12-16 (session 13),
                        # 5 and 100k before: see docs/RESULTS.md#channels-fig-5
  bc_pretrain_updates: 12000  # since session 19: pure BC on the BC buffer when the demonstrations are in
collector:
  total_frames: 400000
  demo_frames: 200000   # first 200k frames by the geodesic planner (+ OU noise 0.1); with 100k and bc_weight 5:
  demo_noise: 0.1       # cross transport 0.621 vs 0.559 v_max without, first passage 13.3 vs 40.5 tau (docs/RESULTS.md)
  demo_label: true      # since session 19, with the BC buffer and pretraining below: then the planner labels the policy's own
                        # states (DAgger-style); validation cross transport 0.646 vs 0.628 v_max, the planner 0.648
                        # (docs/RESULTS.md#what-it-took)
replay:
  bc_capacity: 500000   # BC draws a full batch of labelled real transitions, not the ~1 in 5 of the replay batch
train:
  eval:
    target_actor: true  # best.pt is the best evaluation of either actor (here the one right after the BC pretraining, at
                        # 201k frames, where both are the same)
