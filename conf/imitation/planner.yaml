# The geodesic planner (demonstrator auto in a map world) demonstrates 200k frames with OU noise 0.1, then labels
# the policy's own states (DAgger-style); behaviour cloning with weight 20 on the replay batch's labelled transitions.
# Used by square_rotor_R1 and square_rotor_R5 (their recipes give the validation runs).
defaults:
  - none
  - _self_
frames: 200000
demonstrator: auto
noise: 0.1
label: true
bc_weight: 20.0
