# @package _global_
# Shipped policy mmtorchrl/pretrained/timed_rotor_R5.pt: rotor R=5, free space, timed arrival (T_c = 5 tau)
#   python train.py experiment=timed_rotor_R5
#   python -m mmtorchrl.ship outputs/experiment/timed_rotor_R5/<time>/checkpoints/best.pt timed_rotor_R5 --force
defaults:
  - _base
  - override /motor: rotor
  - override /world: free_space
  - override /task: timed_arrival
  - override /agent: td3   # TD3: 14.1% of arrivals within [T_c, T_c + 1 tau] vs 9.7% with DDPG (docs/RESULTS.md)
motor:
  R: 5.0
agent:
  preact_l2: 0.001      # the default: robust against saturated (bang-bang) actors; full speed matters less here
  bc_weight: 5.0        # behaviour cloning on the demonstrations (TD3+BC style)
collector:
  total_frames: 600000
  demo_frames: 100000   # first 100k frames by the dynamic-programming controller (baseline:dp, + OU noise 0.1),
  demo_baseline: dp     # then BC towards its actions: 29.4% in the window vs 14.1% without (docs/TRAINING.md)
  demo_noise: 0.1
