# The timed baseline (mmtorchrl.controllers.baselines, kind timed) demonstrates 100k frames with OU noise 0.1, then
# labels the policy's own states (DAgger-style); behaviour cloning with weight 20. Used by timed_rotor_R5.
defaults:
  - none
  - _self_
frames: 100000
demonstrator: timed
noise: 0.1
label: true
bc_weight: 20.0
