# @package _global_
# Shipped policy mmtorchrl/pretrained/free_rotor_R3.pt: rotor R=3, free space, navigation
#   python train.py experiment=free_rotor_R3
#   python -m mmtorchrl.ship outputs/free_rotor_R3/checkpoints/best.pt free_rotor_R3
defaults:
  - override /motor: rotor
  - override /world: free_space
  - override /task: navigation
motor:
  R: 3.0
agent:
  preact_l2: 0.0        # no pre-activation penalty: v' may saturate at 1 (full speed)
hydra:
  run:
    dir: outputs/free_rotor_R3/${now:%Y-%m-%d_%H-%M-%S}
