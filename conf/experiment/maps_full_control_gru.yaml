# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_full_control_gru.pt: the full_control generalist with memory
# (agent.memory=gru): maps_full_control's maps, channel settings and planner demonstrations, recurrent TD3 on
# replayed windows
#   python train.py experiment=maps_full_control_gru
defaults:
  - _channel              # cnn_small encoder, 200-step episodes, the slower curriculum (T_d 3000)
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: full_control
  - override /imitation: planner_bc  # 200k planner demonstrations (one planner per map), labels, BC from its own buffer
agent:
  memory: gru             # a GRU (128) in actor and critic
train:
  eval:
    maps_seed: 10000      # best.pt chosen on the validation split's first 64 maps, none of them trained on
