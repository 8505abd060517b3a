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
  - override /imitation: dp_stay   # 100k frames by the DP (+ OU noise 0.1), then its labels of the policy's own states
                                   # (DAgger), BC weight 20: validation (seed 7) transport 0.923 [0.921, 0.925] vs 0.915
                                   # without imitation and the steer baseline's 0.919; first arrival 0.671 vs 0.668 tau,
                                   # sigma at lambda 0.194 1.542 vs 1.541a; a second seed (env.seed=1) 0.923 too (docs/RESULTS.md)
motor:
  R: 1.0
agent:
  preact_l2: 0.0        # no pre-activation penalty: w' may saturate (a rotor's full turn)
collector:
  total_frames: 600000
train:
  eval:
    target_actor: true  # evaluate the Polyak-averaged target actor too; best.pt = the better of the two
ship:
  actor: target         # the Polyak-averaged target actor (without imitation: transport 0.915 vs 0.911 online)
  mirror: false         # a symmetrised rotor loses its circling direction at the target: distance 1.63a vs 1.51a
