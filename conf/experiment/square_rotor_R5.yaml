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
  - override /imitation: planner  # 200k frames by the geodesic planner (+ OU noise 0.1), then its labels of the policy's
                                  # own states (DAgger-style BC, weight 20): validation square transport 0.655 vs 0.593
                                  # v_max without the labels, first passage 7.91 vs 8.51 tau; with 100k frames, weight 5
                                  # and no labels 0.576 vs 0.563 without imitation, first passage 8.52 vs 8.90 tau (seed 1:
                                  # 0.629, 8.05; docs/RESULTS.md#channels-fig-5)
motor:
  R: 5.0
agent:
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
collector:
  total_frames: 400000
