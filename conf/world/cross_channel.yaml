# The paper's cross channel (32 px wide, 10x10 concave shapes in three lanes).
name: cross_channel
periodic: false   # false: the finite 122-px test channel; true: unbounded along y (period 36)
