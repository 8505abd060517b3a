# Arrival at t >= T_c gives +1, before T_c gives -1; the episode ends either way. Elapsed time is observed.
name: timed_arrival
threshold: 1.0
T_c: 5.0          # earliest allowed arrival time in tau
