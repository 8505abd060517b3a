# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_rotor_R1.pt: the rotor R=1 generalist (generated maps, navigation)
#   python train.py experiment=maps_rotor_R1
defaults:
  - _channel              # cnn_small encoder, 200-step episodes, the slower curriculum (T_d 3000)
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: rotor
motor:
  R: 1.0
