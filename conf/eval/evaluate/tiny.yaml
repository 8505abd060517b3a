# Tiny protocol sizes for tests and smoke runs (same keys as paper.yaml).
defaults:
  - paper
  - _self_
policy_maps:
  points: 9
steering:
  points: 9
local:
  targets: [[10, 0], [-10, 0]]
  targets_translator: [[10, 0], [0, -10]]
  duration: 1.0
  animation_frames: 5
  runs: 4
  distance_duration: 2.0
  steady_from: 1.0
free_space:
  runs: 4
  duration: 2.0
  record_every: 2
  show: 2
localization:
  lambdas: [0.0, 0.434]
  runs: 3
  duration: 2.0
  warmup: 0.5
channels:
  first_passage_runs: 4
  first_passage_max: 3.0
  transport_runs: 3
  transport_duration: 2.0
  transport_goal_distance: 200.0
  record_every: 2
  show: 2
  bins: 10
timed_arrival:
  runs: 8
  max_duration: 7.0
  show: 2
  bins: 10
generalisation:
  maps: 1
  runs: 2
  fixed: [square_channel, chip]
  fixed_runs: 2
  show: 1
  time_limit: 8.0
  channel_policies: [square_rotor_R1]
