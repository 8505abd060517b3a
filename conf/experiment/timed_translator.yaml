# @package _global_
# Shipped policy mmtorchrl/pretrained/timed_translator.pt: translator, free space, timed arrival (T_c = 5 tau)
#   python train.py experiment=timed_translator
#   python -m mmtorchrl.ship outputs/experiment/timed_translator/<time>/checkpoints/best.pt timed_translator --force
defaults:
  - _base
  - override /motor: translator
  - override /world: free_space
  - override /task: timed_arrival
agent:
  preact_l2: 0.001      # the default: robust against saturated (bang-bang) actors; full speed matters less here
collector:
  total_frames: 1200000
train:
  eval:
    every_frames: 50000   # best.pt = best success, ties broken by mean arrival time
