# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_rotor_R1.pt: rotor R=1, cross channel (finite), navigation
#   python train.py experiment=cross_rotor_R1
#   python -m mmtorchrl.ship outputs/experiment/cross_rotor_R1/<time>/checkpoints/best.pt cross_rotor_R1 --force
defaults:
  - _channel
  - override /motor: rotor
  - override /world: cross_channel
  - override /task: navigation
  - override /agent: td3   # TD3: cross transport 0.770 v_max vs 0.729 with DDPG (docs/RESULTS.md)
motor:
  R: 1.0
agent:
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
  bc_weight: 20.0       # since session 18: behaviour cloning on the planner's demonstrations and labels (below), from BC's own
                        # buffer: validation cross transport 0.784 vs 0.768 v_max, first passage 7.27 vs 7.46 tau
                        # (docs/RESULTS.md#what-it-took)
  bc_pretrain_updates: 12000  # since session 19: pure BC on that buffer when the demonstrations are in (validation 0.795 vs
                        # 0.784 without, the planner 0.804; docs/RESULTS.md#what-it-took)
collector:
  total_frames: 400000
  demo_frames: 200000   # first 200k frames by the geodesic planner (+ OU noise 0.1), as the rotor R=5 recipes
  demo_noise: 0.1
  demo_label: true      # then the planner labels the policy's own states (DAgger-style)
replay:
  bc_capacity: 500000   # BC draws a full batch of labelled real transitions, not the ~1 in 5 of the replay batch
train:
  eval:
    target_actor: true  # best.pt is the best evaluation of either actor (here right after the BC pretraining, at 201k
                        # frames, where both are the same; at 375k frames, the online actor, without it)
ship:
  actor: online         # of best.pt (without the pretraining: validation transport 0.784 online vs 0.785 target)
