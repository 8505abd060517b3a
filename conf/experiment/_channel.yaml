# @package _global_
# Shared by the channel recipes of full-control and rotors (not a recipe itself). The translator
# channel recipes list _base instead: they keep the translator's 500-step episodes and curriculum.
defaults:
  - _base
agent:
  encoder: cnn_small    # two strided convs -> MLP: learns the channel (mlp_sensor reached ~20% eval success) at
                        # a fraction of the paper conv net's cost per update (docs/TRAINING.md)
collector:
  total_frames: 300000
env:
  max_steps: 200        # 20 tau: the zig-zag path to a target is longer than its distance
train:
  curriculum:
    T_d: 3000           # slower than the free-space 1000 episodes: the channel is harder
