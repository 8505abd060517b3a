# @package _global_
# Shipped policy mmtorchrl/pretrained/free_translator.pt: translator, free space, navigation task (used for transport, first arrival and sigma)
#   python train.py experiment=free_translator
#   python -m mmtorchrl.cli.ship outputs/experiment/free_translator/<time>/checkpoints/best.pt free_translator --force
defaults:
  - _base
  - override /motor: translator
  - override /world: free_space
  - override /task: navigation   # the localization-task run (same budget) did worse: transport 0.287 vs 0.302 v_max
agent:
  preact_l2: 0.0        # no pre-activation penalty: v' may saturate at 1 (full speed)
collector:
  total_frames: 1200000
train:
  eval:
    every_frames: 50000   # best.pt = best success, ties broken by mean arrival time
