# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_full_control.pt: the full_control generalist (generated maps, navigation)
#   python train.py experiment=maps_full_control
defaults:
  - _maps                 # 64 generated maps of every family, TD3, the channels' settings, 400k frames
  - override /motor: full_control
