# @package _global_
# Shipped policy mmtorchrl/pretrained/cross_rotor_R1.pt: rotor R=1, cross channel (finite), navigation
#   python train.py experiment=cross_rotor_R1
#   python -m mmtorchrl.cli.ship outputs/experiment/cross_rotor_R1/<time>/checkpoints/best.pt cross_rotor_R1 --force
defaults:
  - _planner_bc           # 200k planner demonstrations, BC (weight 20) from its own buffer, 12k pure-BC steps, imitation.label
  - override /motor: rotor
  - override /world: cross_channel
  - override /task: navigation
  - override /agent: td3   # TD3: cross transport 0.770 v_max vs 0.729 with DDPG (docs/RESULTS.md)
# The planner cloning of _planner_bc: the demonstrations, imitation.label and BC's own buffer, validation cross
# transport 0.784 vs 0.768 v_max, first passage 7.27 vs 7.46 tau; the 12k pretraining steps, 0.795 vs 0.784 without,
# the planner 0.804 (docs/TRAINING.md). best.pt: right after the pretraining, at 201k
# frames, where both actors are the same (at 375k frames, the online actor, without it).
motor:
  R: 1.0
agent:
  preact_l2: 0.001      # keep: with 0 an mlp_sensor actor saturated into spinning in place (w'=1, v'=0)
ship:
  actor: online         # of best.pt (without the pretraining: validation transport 0.784 online vs 0.785 target)
