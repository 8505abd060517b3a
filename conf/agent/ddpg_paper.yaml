# DDPG exactly as Table 1 of the paper (lr 2.5e-4, batch 64); the default agent=ddpg trains faster on a CPU.
defaults:
  - ddpg
  - _self_
lr_actor: 2.5e-4       # Adam learning rate of the actor (Table 1)
lr_critic: 2.5e-4      # Adam learning rate of the critic (Table 1)
batch_size: 64         # minibatch size B (Table 1)
