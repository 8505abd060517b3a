# @package _global_
# Shipped policy mmtorchrl/pretrained/free_rotor_R5.pt: rotor R=5, free space, localization task (used for transport, first arrival and sigma)
#   python train.py experiment=free_rotor_R5
#   python -m mmtorchrl.cli.ship outputs/experiment/free_rotor_R5/<time>/checkpoints/best.pt free_rotor_R5 --force   (exports as ship: below)
defaults:
  - _base
  - override /motor: rotor
  - override /world: free_space
  - override /task: localization   # reward for every step within 1a: arrive fast, then stay (serves every free-space protocol)
  - override /imitation: steer     # 100k frames by the steering rule (+ OU noise 0.1), then BC (weight 5) towards its
                                   # actions: without them the actor's steering law saturated (bang-bang, transport
                                   # 0.02 v_max lower)
motor:
  R: 5.0
agent:
  preact_l2: 0.0        # no pre-activation penalty (1e-3, 3e-3 and 1e-2 widened the station-keeping circle, docs/RESULTS.md)
collector:
  total_frames: 600000
train:
  eval:
    target_actor: true  # evaluate the Polyak-averaged target actor too; best.pt = the better of the two
ship:
  actor: best           # the actor that won best.pt's evaluation
