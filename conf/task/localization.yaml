# Reward 1 while |r - r_target| < threshold; the episode does not end at arrival.
name: localization
threshold: 1.0
T_c: 5.0          # unused by this task
