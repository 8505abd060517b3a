# @package _global_
# Shipped policy mmtorchrl/pretrained/timed_translator.pt: translator, free space, timed arrival (T_c = 5 tau)
#   python train.py experiment=timed_translator
#   python -m mmtorchrl.cli.ship outputs/experiment/timed_translator/<time>/checkpoints/best.pt timed_translator --force
# TD3 imitating the timed DP controller (imitation=dp) on its own states (DAgger-style imitation.label), best.pt by
# the protocol's in-window fraction at the protocol's distance; 15.9% in the window vs 6.5% for TD3 alone with
# best.pt by success (docs/RESULTS.md#timed-arrival-fig-6). A second seed: docs/RESULTS.md.
defaults:
  - _base
  - override /motor: translator
  - override /world: free_space
  - override /task: timed_arrival
  - override /agent: td3
  - override /imitation: dp
agent:
  preact_l2: 0.001      # the default: robust against saturated (bang-bang) actors
collector:
  total_frames: 2000000
imitation:
  frames: 200000        # first 200k frames by the dynamic-programming controller (+ OU noise 0.1), then its labels
                        # of the policy's own states (DAgger): BC (weight 20) on every frame
train:
  eval:
    every_frames: 50000
    num_episodes: 500
    min_distance: 28.284  # the protocol's (0, 0) -> (20, 20), at every evaluation goal
    max_distance: 28.284
    criterion: window     # best.pt = most arrivals within [T_c, T_c + 1 tau] (the protocol's in_window)
    target_actor: true    # either actor may win best.pt ...
ship:
  actor: best             # ... and the winner is exported
