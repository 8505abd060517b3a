# @package _global_
# Shipped policy mmtorchrl/pretrained/square_full_control.pt: full_control, square channel (finite), navigation
#   python train.py experiment=square_full_control
#   python -m mmtorchrl.cli.ship outputs/experiment/square_full_control/<time>/checkpoints/best.pt square_full_control --force   (exports as ship: below)
defaults:
  - _planner_bc           # 200k planner demonstrations, BC (weight 20) from its own buffer, 12k pure-BC steps
  - override /motor: full_control
  - override /world: square_channel
  - override /task: navigation
  - override /agent: td3   # TD3: square transport 0.741 v_max vs 0.681 with DDPG (docs/RESULTS.md)
# The planner cloning of _planner_bc: 200k demonstrations, validation transport 0.764 vs 0.749 v_max (a 300k TD3 run
# without them), first passage 6.68 vs 6.77 tau; BC's own buffer and the pretraining, with the run stopping there:
# validation 0.769 vs 0.764 v_max, the planner 0.769 (docs/TRAINING.md).
agent:
  preact_l2: 0.0001     # 0 saturates the actor (eval success 0.19, spinning); 1e-3 keeps v' below 1
                        # (DDPG square transport 0.640 vs 0.681 v_max with 1e-4, docs/TRAINING.md)
collector:
  total_frames: ${imitation.frames}  # the demonstrations (157 batches of 1280: 200960 frames), the pretraining, its
                        # evaluation, and nothing after: the same run to 400k moved best.pt to later, noisier-ranked
                        # evaluations worth 0.761-0.766
imitation:
  label: false          # the run ends with the demonstrations: no states of the policy's own to label
ship:
  actor: online         # of best.pt (the last evaluation, right after the pretraining, where both actors are the same),
  mirror: true          # mirror-symmetric: validation 0.769 (mirror) vs 0.768 v_max (docs/TRAINING.md)
