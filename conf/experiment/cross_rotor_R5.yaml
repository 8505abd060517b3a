# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_rotor_R5.pt: rotor R=5, cross channel (finite), navigation
#   python train.py experiment=cross_rotor_R5
#   python -m mmtorchrl.ship outputs/experiment/cross_rotor_R5/<time>/checkpoints/best.pt cross_rotor_R5
defaults:
  - override /motor: rotor
  - override /world: cross_channel
  - override /task: navigation
motor:
  R: 5.0
agent:
  encoder: mlp_sensor   # MLP on target + flattened 30x30 sensor: the paper's conv net costs ~1 s per update here
  preact_l2: 0.001      # keep: with 0 the sensor MLP saturated into spinning in place (w'=1, v'=0)
collector:
  total_frames: 300000
train:
  eval:
    every_frames: 25000   # best.pt = best success, ties broken by mean arrival time
hydra:
  run:
    dir: outputs/experiment/cross_rotor_R5/${now:%Y-%m-%d_%H-%M-%S}
