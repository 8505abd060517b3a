# @package _global_
# Shipped policy mmtorchrl/pretrained/timed_rotor_R5.pt: rotor R=5, free space, timed arrival (T_c = 5 tau)
#   python train.py experiment=timed_rotor_R5
#   python -m mmtorchrl.cli.ship outputs/experiment/timed_rotor_R5/<time>/checkpoints/best.pt timed_rotor_R5 --force
defaults:
  - _base
  - override /motor: rotor
  - override /world: free_space
  - override /task: timed_arrival
  - override /agent: td3   # TD3: 14.1% of arrivals within [T_c, T_c + 1 tau] vs 9.7% with DDPG (docs/RESULTS.md)
  - override /imitation: timed  # 100k frames by the timed baseline (+ OU noise 0.1), then its labels of the policy's own
                                # states (DAgger), BC weight 20: validation (seed 7, 5000 runs) 31.8% in the window, 1.1%
                                # early vs 30.5%, 0.4% with the DP's (imitation=dp; a second training seed 32.0% / 0.8%
                                # vs 30.4% / 0.5%); the timed baseline 32.5% / 0.8%; the labels: 30.5% vs 27.9% without
                                # (docs/RESULTS.md)
motor:
  R: 5.0
agent:
  preact_l2: 0.001      # the default: robust against saturated (bang-bang) actors; full speed matters less here
collector:
  total_frames: 600000
train:
  eval:
    num_episodes: 500
    min_distance: 28.284  # the protocol's (0, 0) -> (20, 20), at every evaluation goal
    max_distance: 28.284
    criterion: window     # best.pt = most arrivals within [T_c, T_c + 1 tau] (the protocol's in_window)
    target_actor: true    # either actor may win best.pt (here the target actor's evaluation, at 476k frames)
ship:
  actor: online           # the online actor of best.pt: validation 31.8% vs the target actor's 31.1% (1.4% early)
