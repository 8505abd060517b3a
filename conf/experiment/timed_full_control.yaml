# @package _global_
# Shipped policy mmtorchrl/pretrained/timed_full_control.pt: full_control, free space, timed arrival (T_c = 5 tau)
#   python train.py experiment=timed_full_control
#   python -m mmtorchrl.cli.ship outputs/experiment/timed_full_control/<time>/checkpoints/best.pt timed_full_control --force   (exports as ship: below)
defaults:
  - _base
  - override /motor: full_control
  - override /world: free_space
  - override /task: timed_arrival
  - override /agent: td3   # TD3 (twin critics, delayed actor): 96.9% of arrivals within [T_c, T_c + 1 tau] vs 76.7% with DDPG
agent:
  preact_l2: 0.001      # the default: robust against saturated (bang-bang) actors; full speed matters less here
  bc_weight: 20.0       # behaviour cloning towards the DP's actions (TD3+BC style), since session 22
collector:
  total_frames: 600000
  demo_frames: 100000   # first 100k frames by the timed DP (baseline:dp, + OU noise 0.1), then the DP labels the
  demo_baseline: dp     # policy's own states (demo_label), as timed_rotor_R5: validation (seed 7, 5000 runs) 99.8% in
  demo_noise: 0.1       # the window, 0.1% early vs 96.4% / 0.0% before and the timed baseline's 99.7% / 0.2%; with the
  demo_label: true      # timed baseline as demonstrator (demo_baseline=timed) 99.3% / 0.5% (docs/RESULTS.md)
train:
  eval:
    num_episodes: 500
    min_distance: 28.284  # the protocol's (0, 0) -> (20, 20), at every evaluation goal
    max_distance: 28.284
    criterion: window     # best.pt = most arrivals within [T_c, T_c + 1 tau] (the protocol's in_window)
    target_actor: true    # either actor may win best.pt
ship:
  actor: online           # the online actor: 99.8% vs the target actor's 99.0% (1.0% early) on the validation run
