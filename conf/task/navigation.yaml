# Reward 1 and episode end when |r - r_target| < threshold.
name: navigation
threshold: 1.0    # arrival radius in a
T_c: 5.0          # unused by this task
