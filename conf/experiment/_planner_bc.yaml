# @package _global_
# Shared by the channel recipes that clone the geodesic planner (square_full_control, cross_full_control,
# cross_rotor_R1, cross_rotor_R5; not a recipe itself). Each line was chosen on a validation run (seed 7):
# docs/RESULTS.md#what-it-took has the runs, the recipes' own comments say what each one changed.
defaults:
  - _channel
collector:
  total_frames: 400000
  demo_frames: 200000   # first 200k frames by the geodesic planner (collector.demo_baseline: auto) ...
  demo_noise: 0.1       # ... with OU noise 0.1 on its actions; its clean action is the BC target
  demo_label: true      # then the planner labels the policy's own states with its action (DAgger-style)
replay:
  bc_capacity: 500000   # BC draws a full batch of labelled real transitions from its own buffer, not the ~1 in 5
                        # of the replay batch
agent:
  bc_weight: 20.0       # behaviour cloning towards those labels, beside the TD3/DDPG actor loss (TD3+BC style)
  bc_pretrain_updates: 12000  # pure BC on that buffer when the demonstrations are in, then an evaluation
train:
  eval:
    target_actor: true  # best.pt is the best evaluation of either actor (online or the Polyak-averaged target)
