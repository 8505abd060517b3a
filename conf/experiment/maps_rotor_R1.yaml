# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_rotor_R1.pt: the rotor R=1 generalist (generated maps, navigation)
#   python train.py experiment=maps_rotor_R1
defaults:
  - _channel              # cnn_small encoder, 200-step episodes, the slower curriculum (T_d 3000)
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: rotor
  - override /imitation: planner_bc  # 200k planner demonstrations (one planner per map), labels, BC from its own buffer
motor:
  R: 1.0
train:
  eval:
    maps_seed: 10000      # best.pt chosen on the validation split's first 64 maps, none of them trained on
