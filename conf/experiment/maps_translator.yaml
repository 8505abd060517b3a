# @package _global_
# Shipped policy mmtorchrl/pretrained/maps_translator.pt: the translator generalist (generated maps, navigation)
#   python train.py experiment=maps_translator
defaults:
  - _base                 # not _channel: the translator keeps its own 500-step episodes and curriculum
  - _maps                 # 64 generated maps of every family, TD3, 400k frames
  - override /motor: translator
agent:
  encoder: cnn_small      # as the other map recipes
  preact_l2: 0.0001       # as the translator's channel recipes (0 saturates v')
