# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_translator_gru.pt: the translator generalist with memory
# (agent.memory=gru): maps_translator's maps and episodes, a ten times faster curriculum, the planner's
# demonstrations (the descent rule on each map), recurrent TD3 on replayed windows
#   python train.py experiment=maps_translator_gru
defaults:
  - _base                 # not _channel: the translator keeps its own 500-step episodes
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: translator
  - override /imitation: planner_bc  # 200k planner demonstrations (one planner per map), labels, BC from its own buffer
agent:
  encoder: cnn_small      # as the other map recipes
  preact_l2: 0.0001       # as the translator's channel recipes (0 saturates v')
  memory: gru             # a GRU (128) in actor and critic
train:
  curriculum:
    T_d: 400              # the translator's 4000 episodes leave its own frames at a third of the maps' distances
  eval:
    maps_seed: 10000      # best.pt chosen on the validation split's first 64 maps, none of them trained on
