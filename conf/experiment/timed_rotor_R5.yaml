# @package _global_
# Shipped policy mmtorchrl/pretrained/timed_rotor_R5.pt: rotor R=5, free space, timed arrival (T_c = 5 tau)
#   python train.py experiment=timed_rotor_R5
#   python -m mmtorchrl.ship outputs/experiment/timed_rotor_R5/<time>/checkpoints/best.pt timed_rotor_R5 --force
defaults:
  - _base
  - override /motor: rotor
  - override /world: free_space
  - override /task: timed_arrival
  - override /agent: td3   # TD3: 14.1% of arrivals within [T_c, T_c + 1 tau] vs 9.7% with DDPG (docs/RESULTS.md)
motor:
  R: 5.0
agent:
  preact_l2: 0.001      # the default: robust against saturated (bang-bang) actors; full speed matters less here
  bc_weight: 20.0       # behaviour cloning towards the DP's actions (TD3+BC style); 5 until session 16
collector:
  total_frames: 600000
  demo_frames: 100000   # first 100k frames by the dynamic-programming controller (baseline:dp, + OU noise 0.1),
  demo_baseline: dp     # then BC towards its actions: 29.4% in the window vs 14.1% without (docs/TRAINING.md)
  demo_noise: 0.1
  demo_label: true      # ... and after them the DP labels the policy's own states (DAgger), as timed_translator, since
                        # session 16: validation (5000 runs) 30.5% in the window, 0.4% early vs 27.9%, 1.6% before
train:
  eval:
    num_episodes: 500
    min_distance: 28.284  # the protocol's (0, 0) -> (20, 20), at every evaluation goal
    max_distance: 28.284
    criterion: window     # best.pt = most arrivals within [T_c, T_c + 1 tau] (the protocol's in_window)
    target_actor: true    # either actor may win best.pt ...
ship:
  actor: best             # ... and the winner is exported (here the target actor, best.pt at 576k frames)
