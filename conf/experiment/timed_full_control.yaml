# @package _global_
# Shipped policy mmtorchrl/pretrained/timed_full_control.pt: full_control, free space, timed arrival (T_c = 5 tau)
#   python train.py experiment=timed_full_control
#   python -m mmtorchrl.ship outputs/experiment/timed_full_control/<time>/checkpoints/best.pt timed_full_control --force
defaults:
  - _base
  - override /motor: full_control
  - override /world: free_space
  - override /task: timed_arrival
  - override /agent: td3   # TD3 (twin critics, delayed actor): 96.9% of arrivals within [T_c, T_c + 1 tau] vs 76.7% with DDPG
agent:
  preact_l2: 0.001      # the default: robust against saturated (bang-bang) actors; full speed matters less here
collector:
  total_frames: 600000
