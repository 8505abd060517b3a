# @package _global_
# Shared by the generalist recipes (maps_full_control, maps_rotor_R1, maps_translator; not a recipe itself): one
# policy for maps it has never seen, trained on generated maps of every family (evaluate.py experiment=generalisation
# runs it on the held-out test maps, the channels and the chip maps). The recipe lists _channel (full-control, rotor)
# or _base (translator: its own 500-step episodes and curriculum) before this file.
defaults:
  - override /world: random
  - override /task: navigation
  - override /agent: td3
world:
  family: mixed           # obstacles, porous, maze, channel in turn
  maps: 64                # seeds 0-63 of the training split (mmtorchrl/eval/splits.py): one map per motor of the batch
collector:
  total_frames: 400000
train:
  eval:
    target_actor: true    # best.pt is the best evaluation of either actor (online or the Polyak-averaged target)
ship:
  actor: best             # of best.pt: the actor whose evaluation won it, as evaluate.py measures a best.pt
