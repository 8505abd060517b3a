# @package _global_
# Shipped policy mmtorchrl/pretrained/free_rotor_R3.pt: rotor R=3, free space, localization task (used for transport, first arrival and sigma)
#   python train.py experiment=free_rotor_R3
#   python -m mmtorchrl.ship outputs/experiment/free_rotor_R3/<time>/checkpoints/best.pt free_rotor_R3 --force
defaults:
  - _base
  - override /motor: rotor
  - override /world: free_space
  - override /task: localization   # reward for every step within 1a: arrive fast, then stay (serves every free-space protocol)
motor:
  R: 3.0
agent:
  preact_l2: 0.0        # no pre-activation penalty: v' may saturate at 1 (full speed)
collector:
  total_frames: 600000
