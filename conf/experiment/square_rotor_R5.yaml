# @package _global_
# Shipped policy mmtorchrl/pretrained/square_rotor_R5.pt: rotor R=5, square channel (finite), navigation
#   python train.py experiment=square_rotor_R5
#   python -m mmtorchrl.cli.ship outputs/experiment/square_rotor_R5/<time>/checkpoints/best.pt square_rotor_R5 --force
defaults:
  - _channel
  - override /motor: rotor
  - override /world: square_channel
  - override /task: navigation
  - override /agent: td3   # TD3: square transport 0.562 v_max vs 0.265 with DDPG (docs/RESULTS.md)
motor:
  R: 5.0
agent:
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
  bc_weight: 20.0       # behaviour cloning on the demonstrations (TD3+BC style); 20 and 200k frames since 2026-12-16 (session 13),
                        # 5 and 100k before: see docs/RESULTS.md#channels-fig-5
collector:
  total_frames: 400000
  demo_frames: 200000   # first 200k frames by the geodesic planner (+ OU noise 0.1); with 100k and bc_weight 5:
  demo_noise: 0.1       # square transport 0.576 vs 0.563 v_max without, first passage 8.52 vs 8.90 tau (seed 1: 0.629, 8.05; docs/RESULTS.md)
  demo_label: true      # then the planner labels the policy's own states (DAgger-style BC), since session 16: validation
                        # square transport 0.655 vs 0.593 v_max without, first passage 7.91 vs 8.51 tau (docs/RESULTS.md#channels-fig-5)
