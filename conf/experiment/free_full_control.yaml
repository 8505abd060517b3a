# @package _global_
# Shipped policy mmtorchrl/pretrained/free_full_control.pt: full_control, free space, localization task (used for transport, first arrival and sigma)
#   python train.py experiment=free_full_control
#   python -m mmtorchrl.ship outputs/experiment/free_full_control/<time>/checkpoints/best.pt free_full_control --force   (exports as ship: below)
defaults:
  - _base
  - override /motor: full_control
  - override /world: free_space
  - override /task: localization   # reward for every step within 1a: arrive fast, then stay (serves every free-space protocol)
agent:
  preact_l2: 0.0        # no pre-activation penalty: v' may saturate at 1 (full speed)
collector:
  total_frames: 600000
ship:
  actor: target         # the Polyak-averaged target actor: transport 0.911 vs 0.908 (online) on a validation run (docs/RESULTS.md)
  mirror: true          # mirror-symmetric: transport 0.920 with the target actor; first arrival and distance at the target unchanged
