# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_rotor_R1_gru.pt: the rotor R=1 generalist with memory (agent.memory=gru):
# maps_rotor_R1's maps, channel settings and planner demonstrations, recurrent TD3 on replayed windows
#   python train.py experiment=maps_rotor_R1_gru
defaults:
  - _channel              # cnn_small encoder, 200-step episodes, the slower curriculum (T_d 3000)
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: rotor
  - override /imitation: planner_bc  # 200k planner demonstrations (one planner per map), labels, BC from its own buffer
motor:
  R: 1.0
agent:
  memory: gru             # a GRU (128) in actor and critic
train:
  eval:
    maps_seed: 10000      # best.pt chosen on the validation split's first 64 maps, none of them trained on
