# The paper's square channel (29 px wide, 9x9 squares in three zig-zag lanes).
name: square_channel
periodic: false   # false: the finite 109-px test channel; true: unbounded along y (period 32)
