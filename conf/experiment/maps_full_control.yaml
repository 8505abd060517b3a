# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_full_control.pt: the full_control generalist (generated maps, navigation)
#   python train.py experiment=maps_full_control
defaults:
  - _channel              # cnn_small encoder, 200-step episodes, the slower curriculum (T_d 3000)
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: full_control
