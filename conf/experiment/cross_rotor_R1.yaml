# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_rotor_R1.pt: rotor R=1, cross channel (finite), navigation
#   python train.py experiment=cross_rotor_R1
#   python -m mmtorchrl.ship outputs/experiment/cross_rotor_R1/<time>/checkpoints/best.pt cross_rotor_R1
defaults:
  - override /motor: rotor
  - override /world: cross_channel
  - override /task: navigation
motor:
  R: 1.0
agent:
  encoder: cnn_small    # two strided convs -> MLP: learns the channel (mlp_sensor reached ~20% eval success) at
                        # a fraction of the paper conv net's cost per update (docs/TRAINING.md)
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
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
    dir: outputs/experiment/cross_rotor_R1/${now:%Y-%m-%d_%H-%M-%S}
