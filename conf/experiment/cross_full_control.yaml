# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_full_control.pt: full_control, cross channel (finite), navigation
#   python train.py experiment=cross_full_control
#   python -m mmtorchrl.cli.ship outputs/experiment/cross_full_control/<time>/checkpoints/best.pt cross_full_control --force   (exports as ship: below)
defaults:
  - _planner_bc           # 200k planner demonstrations, BC (weight 20) from its own buffer, 12k pure-BC steps, imitation.label
  - override /motor: full_control
  - override /world: cross_channel
  - override /task: navigation
# The planner cloning of _planner_bc, 400k frames (without it 300k gave cross transport 0.700 v_max and 600k 0.737,
# docs/TRAINING.md): 200k demonstrations and imitation.bc_weight 20, validation 0.771 vs 0.761 v_max, first passage
# 7.44 vs 7.56 tau, against 100k and bc_weight 5; imitation.label with BC's own buffer, 0.787 vs 0.770, and the 12k
# pretraining steps, 0.793 vs 0.787 without, the planner 0.798 (docs/TRAINING.md).
agent:
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
ship:
  actor: online         # of best.pt (at 401k frames, the online actor's evaluation): validation transport 0.793 (online)
  mirror: false         # vs 0.788 (target) (docs/TRAINING.md)
