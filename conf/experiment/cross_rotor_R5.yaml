# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_rotor_R5.pt: rotor R=5, cross channel (finite), navigation
#   python train.py experiment=cross_rotor_R5
#   python -m mmtorchrl.ship outputs/experiment/cross_rotor_R5/<time>/checkpoints/best.pt cross_rotor_R5 --force
defaults:
  - _channel
  - override /motor: rotor
  - override /world: cross_channel
  - override /task: navigation
motor:
  R: 5.0
agent:
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
