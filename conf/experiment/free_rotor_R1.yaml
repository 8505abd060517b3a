# @package _global_
# Shipped policy mmtorchrl/pretrained/free_rotor_R1.pt: rotor R=1, free space, localization task (used for transport, first arrival and sigma)
#   python train.py experiment=free_rotor_R1
#   python -m mmtorchrl.cli.ship outputs/experiment/free_rotor_R1/<time>/checkpoints/best.pt free_rotor_R1 --force   (exports as ship: below)
defaults:
  - _base
  - override /motor: rotor
  - override /world: free_space
  - override /agent: td3   # TD3: transport 0.910 v_max vs 0.888 with DDPG (docs/RESULTS.md)
  - override /task: localization   # reward for every step within 1a: arrive fast, then stay (serves every free-space protocol)
motor:
  R: 1.0
agent:
  preact_l2: 0.0        # no pre-activation penalty: w' may saturate (a rotor's full turn)
  bc_weight: 20.0       # behaviour cloning towards the DP's actions (TD3+BC style), since session 22
collector:
  total_frames: 600000
  demo_frames: 100000   # first 100k frames by baseline:dp (+ OU noise 0.1), then the DP labels the policy's own states
  demo_baseline: dp     # (demo_label, DAgger): validation (seed 7) transport 0.923 [0.921, 0.925] vs 0.915 without
  demo_noise: 0.1       # demonstrations and the steer baseline's 0.919; first arrival 0.671 vs 0.668 tau, sigma at
  demo_label: true      # lambda 0.194 1.542 vs 1.541a; a second seed (env.seed=1) 0.923 too (docs/RESULTS.md)
  demo_dp:
    objective: stay     # within +-6.2a of the target the DP minimising the distance over 3 tau (sigma) ...
    far: transport      # ... beyond its grid the transport DP's controller (the steer rule until session 22)
train:
  eval:
    target_actor: true  # evaluate the Polyak-averaged target actor too; best.pt = the better of the two
ship:
  actor: target         # the Polyak-averaged target actor (as before session 22: transport 0.915 vs 0.911 online then)
  mirror: false         # a symmetrised rotor loses its circling direction at the target: distance 1.63a vs 1.51a
