# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_rotor_R5.pt: rotor R=5, cross channel (finite), navigation
#   python train.py experiment=cross_rotor_R5
#   python -m mmtorchrl.cli.ship outputs/experiment/cross_rotor_R5/<time>/checkpoints/best.pt cross_rotor_R5 --force
defaults:
  - _planner_bc           # 200k planner demonstrations, BC (weight 20) from its own buffer, 12k pure-BC steps, imitation.label
  - override /motor: rotor
  - override /world: cross_channel
  - override /task: navigation
# The planner cloning of _planner_bc: with 100k demonstrations and imitation.bc_weight 5 cross transport 0.621 vs
# 0.559 v_max without, first passage 13.3 vs 40.5 tau (docs/RESULTS.md#channels-fig-5); 200k and bc_weight 20, with
# imitation.label, BC's own buffer and the pretraining: validation cross transport 0.646 vs 0.628 v_max, the planner
# 0.648 (docs/TRAINING.md). best.pt: right after the pretraining, at 201k frames,
# where both actors are the same.
motor:
  R: 5.0
agent:
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
