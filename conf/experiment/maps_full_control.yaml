# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_full_control.pt: the full_control generalist (generated maps, navigation)
#   python train.py experiment=maps_full_control
defaults:
  - _channel              # cnn_small encoder, 200-step episodes, the slower curriculum (T_d 3000)
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: full_control
  - override /imitation: planner_bc  # 200k planner demonstrations (one planner per map), labels, BC from its own buffer
train:
  eval:
    maps_seed: 10000      # best.pt chosen on the validation split's first 64 maps, none of them trained on
