# @package _global_
# Shipped policy mmtorchrl/pretrained/square_translator.pt: translator, square channel (finite), navigation
#   python train.py experiment=square_translator
#   python -m mmtorchrl.ship outputs/experiment/square_translator/<time>/checkpoints/best.pt square_translator
defaults:
  - override /motor: translator
  - override /world: square_channel
  - override /task: navigation
agent:
  encoder: cnn_small    # two strided convs -> MLP: learns the channel (mlp_sensor reached ~20% eval success) at
                        # a fraction of the paper conv net's cost per update (docs/TRAINING.md)
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
collector:
  total_frames: 400000
train:
  eval:
    every_frames: 25000   # best.pt = best success, ties broken by mean arrival time
hydra:
  run:
    dir: outputs/experiment/square_translator/${now:%Y-%m-%d_%H-%M-%S}
