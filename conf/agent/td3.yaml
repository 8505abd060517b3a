# TD3 (twin critics, target policy smoothing, delayed actor) on the same networks as ddpg.
defaults:
  - ddpg
  - _self_
loss: td3              # torchrl TD3Loss
loss_function: smooth_l1  # TD3's usual critic loss
