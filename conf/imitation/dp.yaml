# The dynamic-programming controller (mmtorchrl.controllers.dp; in the square or cross channel the transport DP far
# ahead and the planner nearer) demonstrates 100k frames with OU noise 0.1, then labels the policy's own states
# (DAgger-style); behaviour cloning with weight 20. Used by the timed-arrival recipes and square_translator.
defaults:
  - none
  - _self_
frames: 100000
demonstrator: dp
noise: 0.1
label: true
bc_weight: 20.0
