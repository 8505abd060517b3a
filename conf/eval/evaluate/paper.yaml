# Protocol sizes of the paper (Methods 5.2). Times in tau, lengths in a.
policy_maps:            # Fig. 2: motor at (0,0), theta=0; actions over a grid of targets
  extent: 20.0          # targets in [-extent, extent]^2
  points: 41            # grid points per side
steering:               # (not a paper figure) the action against the heading error phi of a far target
  distance: 30.0        # target distance (30a: the projection radius, so every farther target looks the same)
  points: 73            # values of phi over [-pi, pi] (odd: phi = 0 is one of them)
local:                  # Fig. 3
  targets: [[10, 0], [10, 10], [0, 10], [-10, 10], [-10, 0]]      # full-control and rotor (a-d)
  targets_translator: [[10, 0], [10, 10], [0, 10], [-10, 10], [-10, 0], [-10, -10], [0, -10], [10, -10]]
  duration: 5.0         # trajectory length (localization task: the motor stays at the target)
  animation: true       # also write fig3_local_trajectories.gif (PillowWriter)
  animation_frames: 50
  ahead_distance: 10.0  # Fig. 3f,g: target this far ahead
  runs: 100             # runs averaged in the distance-vs-time curves and the arrival statistics
  distance_duration: 10.0
  steady_from: 5.0      # distance statistics over t >= steady_from
free_space:             # Fig. 4a,b
  runs: 100
  duration: 50.0
  goal: [1000.0, 0.0]
  record_every: 5       # control steps between recorded points of the distance-vs-time curve
  show: 3               # trajectories drawn per policy
localization:           # Fig. 4c
  lambdas: [0.0, 0.194, 0.274, 0.434, 0.613, 0.867, 1.171, 1.939]
  runs: 10              # independent motors per lambda (sigma's CI is over them)
  duration: 3000.0      # steady-state averaging time per motor
  warmup: 50.0          # discarded before the steady state
  goal: [10.0, 0.0]     # from (0, 0, 0)
channels:               # Fig. 5
  worlds: [square_channel, cross_channel]
  start: [14.0, 5.0, 0.0]
  first_passage_runs: 1000      # (14,5,0) -> (14,105) in both finite channels (trajectories: -> (14,115) in the cross one)
  first_passage_max: 300.0      # runs still travelling at this time count as not arrived
  transport_runs: 100           # unbounded (periodic) channel
  transport_duration: 50.0
  transport_goal_distance: 1000.0
  record_every: 5
  show: 3
  bins: 40
timed_arrival:          # Fig. 6
  runs: 1000
  goal: [20.0, 20.0]    # from (0, 0, 0)
  T_c: 5.0
  window: 1.0           # in_window = fraction arriving within [T_c, T_c + window]
  max_duration: 30.0
  show: 3
  bins: 40
generalisation:         # maps no training saw (mmtorchrl/eval/splits.py, docs/EVALUATION.md)
  split: test           # the generated maps' seeds: test (20000-20999) | validation (10000-10999) | train (0-9999)
  families: [obstacles, porous, maze, channel]  # generated families (MapSettings defaults: 60 x 90 a)
  maps: 20              # the first seeds of the split, per family
  runs: 5               # runs per generated map (same start, goal and noise seed for every controller)
  fixed: [square_channel, cross_channel, serpentine, zigzag, chip]  # and fixed maps: channels, mmtorchrl/eval/maps/*.png or .png/.npy paths
  fixed_runs: 20        # runs per fixed map
  show: 2               # runs drawn per controller and map in generalisation_<family>.png (0: no trajectory figures)
  channel_start: [14.0, 5.0]  # the channels' course: from here to (14, 105), Fig. 5f's
  time_limit: 150.0     # runs not arrived by then count as not arrived (tau)
  # shipped channel-specific policies run beside `policies` (those listed there are not repeated); [] for none.
  # The full-map planner of each motor (baseline:planner@<motor>) is added as the reference unless listed.
  channel_policies: [square_full_control, square_rotor_R1, cross_full_control, cross_rotor_R1]
