# @package _global_
# Shared by the channel recipes that clone the geodesic planner (square_full_control, cross_full_control,
# cross_rotor_R1, cross_rotor_R5; not a recipe itself). Each setting of conf/imitation/planner_bc.yaml was chosen
# on a validation run (seed 7): docs/TRAINING.md has the runs, the recipes' own comments say what each
# one changed.
defaults:
  - _channel
  - override /imitation: planner_bc  # 200k planner demonstrations, its labels, BC (weight 20) from BC's own buffer,
                                     # 12k pure-BC steps
collector:
  total_frames: 400000
train:
  eval:
    target_actor: true  # best.pt is the best evaluation of either actor (online or the Polyak-averaged target)
