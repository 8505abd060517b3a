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
  - override /imitation: dp  # 100k frames by the timed DP (+ OU noise 0.1), then its labels of the policy's own states,
                             # BC weight 20, as timed_rotor_R5: validation (seed 7, 5000 runs) 99.8% in the window, 0.1%
                             # early vs 96.4% / 0.0% without imitation and the timed baseline's 99.7% / 0.2%; with the
                             # timed baseline as demonstrator (imitation=timed) 99.3% / 0.5% (docs/RESULTS.md)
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
    target_actor: true    # either actor may win best.pt
ship:
  actor: online           # the online actor: 99.8% vs the target actor's 99.0% (1.0% early) on the validation run
