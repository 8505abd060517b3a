# The steering rule (demonstrator auto in free space: steer_rotor / steer_full_control) demonstrates 100k frames with
# OU noise 0.1; behaviour cloning with weight 5 on the replay batch's demonstrations. Used by free_rotor_R3 and R5.
defaults:
  - none
  - _self_
frames: 100000
demonstrator: auto
noise: 0.1
bc_weight: 5.0
