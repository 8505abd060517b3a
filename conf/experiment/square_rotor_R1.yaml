# @package _global_
# Shipped policy mmtorchrl/pretrained/square_rotor_R1.pt: rotor R=1, square channel (finite), navigation
#   python train.py experiment=square_rotor_R1
#   python -m mmtorchrl.cli.ship outputs/experiment/square_rotor_R1/<time>/checkpoints/best.pt square_rotor_R1 --force   (exports as ship: below)
defaults:
  - _channel
  - override /motor: rotor
  - override /world: square_channel
  - override /task: navigation
  - override /agent: td3   # TD3: square transport 0.746 v_max vs 0.723 with DDPG (docs/RESULTS.md)
  - override /imitation: planner  # 200k frames by the geodesic planner (+ OU noise 0.1), then its labels of the policy's
                                  # own states, BC weight 20: validation square transport 0.775 vs 0.757 v_max, first
                                  # passage 6.53 vs 6.65 tau (the planner 0.776, 6.51 tau; docs/RESULTS.md#channels-fig-5)
motor:
  R: 1.0
agent:
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
collector:
  total_frames: 400000  # 300k without demonstrations (square transport 0.759 v_max on the protocol)
ship:
  actor: online
  mirror: true          # mirror-symmetric: square transport 0.757 vs 0.746, first passage 6.65 vs 6.78 tau on a
                        # validation run (docs/TRAINING.md); in the cross channel no gain (0.769 vs 0.767)
