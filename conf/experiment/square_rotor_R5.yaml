# @package _global_
# Shipped policy mmtorchrl/pretrained/square_rotor_R5.pt: rotor R=5, square channel (finite), navigation
#   python train.py experiment=square_rotor_R5
#   python -m mmtorchrl.ship outputs/experiment/square_rotor_R5/<time>/checkpoints/best.pt square_rotor_R5 --force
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
  bc_weight: 5.0        # behaviour cloning on the demonstrations (TD3+BC style), as the translators and timed_rotor_R5
collector:
  total_frames: 400000
  demo_frames: 100000   # first 100k frames by the geodesic planner (+ OU noise 0.1), since 2026-12-16:
  demo_noise: 0.1       # square transport 0.576 vs 0.563 v_max without, first passage 8.52 vs 8.90 tau (seed 1: 0.629, 8.05; docs/RESULTS.md)
