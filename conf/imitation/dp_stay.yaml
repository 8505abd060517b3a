# imitation=dp with the free-space DP that minimises the distance to the target over 3 tau within its +-6.2a grid
# (the sigma objective) and the transport DP's controller beyond it: for the localization recipes in free space.
defaults:
  - dp
  - _self_
dp:
  objective: stay
  far: transport
