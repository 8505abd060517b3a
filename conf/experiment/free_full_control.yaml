# @package _global_
# Shipped policy mmtorchrl/pretrained/free_full_control.pt: full_control, free space, localization task (used for transport, first arrival and sigma)
#   python train.py experiment=free_full_control
#   python -m mmtorchrl.cli.ship outputs/experiment/free_full_control/<time>/checkpoints/best.pt free_full_control --force   (exports as ship: below)
defaults:
  - _base
  - override /motor: full_control
  - override /world: free_space
  - override /task: localization   # reward for every step within 1a: arrive fast, then stay (serves every free-space protocol)
  - override /imitation: dp_stay   # 100k frames by the DP (+ OU noise 0.1), then its labels of the policy's own states
                                   # (DAgger), BC weight 20: validation (seed 7) transport 0.921 vs 0.920 without imitation
                                   # (target actor, mirror-symmetric), first arrival 0.618 vs 0.619 tau, sigma at lambda
                                   # 0.194 0.821 vs 0.824a; a second seed (env.seed=1) 0.922, 0.618 tau, 0.821a (docs/RESULTS.md)
agent:
  preact_l2: 0.0        # no pre-activation penalty: v' may saturate at 1 (full speed)
collector:
  total_frames: 600000
train:
  eval:
    target_actor: true  # evaluate the Polyak-averaged target actor too; best.pt = the better of the two
ship:
  actor: target         # the Polyak-averaged target actor (transport 0.921 vs 0.917 online on the validation run)
  mirror: false         # mirror-symmetric: sigma 0.829 vs 0.821a, transport equal
