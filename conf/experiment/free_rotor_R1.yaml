# @package _global_
# Shipped policy mmtorchrl/pretrained/free_rotor_R1.pt: rotor R=1, free space, localization task (used for transport, first arrival and sigma)
#   python train.py experiment=free_rotor_R1
#   python -m mmtorchrl.ship outputs/experiment/free_rotor_R1/<time>/checkpoints/best.pt free_rotor_R1 --force   (exports as ship: below)
defaults:
  - _base
  - override /motor: rotor
  - override /world: free_space
  - override /agent: td3   # TD3: transport 0.910 v_max vs 0.888 with DDPG (docs/RESULTS.md)
  - override /task: localization   # reward for every step within 1a: arrive fast, then stay (serves every free-space protocol)
motor:
  R: 1.0
agent:
  preact_l2: 0.0        # no pre-activation penalty: v' may saturate at 1 (full speed)
collector:
  total_frames: 600000
ship:
  actor: target         # the Polyak-averaged target actor: transport 0.915 vs 0.911 (online) on a validation run (docs/RESULTS.md)
  mirror: false         # a symmetrised rotor loses its circling direction at the target: distance 1.63a vs 1.51a
