# @package _global_
# The full-control generalist with memory (agent.memory=gru): maps_full_control's maps and channel settings,
# recurrent TD3 on replayed windows, no demonstrations
#   python train.py experiment=maps_full_control_gru
defaults:
  - _channel              # cnn_small encoder, 200-step episodes, the slower curriculum (T_d 3000)
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: full_control
agent:
  memory: gru             # a GRU (128) in actor and critic
train:
  eval:
    maps_seed: 10000      # best.pt chosen on the validation split's first 64 maps, none of them trained on
