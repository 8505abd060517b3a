# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_full_control.pt: full_control, cross channel (finite), navigation
#   python train.py experiment=cross_full_control
#   python -m mmtorchrl.ship outputs/experiment/cross_full_control/<time>/checkpoints/best.pt cross_full_control
defaults:
  - override /motor: full_control
  - override /world: cross_channel
  - override /task: navigation
agent:
  encoder: cnn_small    # two strided convs -> MLP: learns the channel (mlp_sensor reached ~20% eval success) at
                        # a fraction of the paper conv net's cost per update (docs/TRAINING.md)
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
collector:
  total_frames: 300000
env:
  max_steps: 200        # 20 tau: the zig-zag path to a target is longer than its distance
train:
  curriculum:
    T_d: 3000           # slower than the free-space 1000 episodes: the channel is harder
  eval:
    every_frames: 25000   # best.pt = best success, ties broken by mean arrival time
hydra:
  run:
    dir: outputs/experiment/cross_full_control/${now:%Y-%m-%d_%H-%M-%S}
