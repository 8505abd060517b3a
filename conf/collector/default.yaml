# torchrl Collector over the batched MotorEnv; batches are [env.num_envs, frames_per_batch / env.num_envs].
total_frames: 300000       # training length in motor-steps (frames), all envs together
frames_per_batch: 1280     # frames per collected batch (a multiple of env.num_envs)
updates_per_batch: 40      # gradient updates after each batch (updates per frame = this / frames_per_batch)
warmup_transitions: 2000   # no updates until the replay buffer holds this many transitions
init_random_frames: 0      # frames collected with uniformly random actions before the policy acts
demo_frames: 0             # frames first collected by the classical baseline (the geodesic planner in maps,
                           # mmtorchrl.controllers.baselines) at the curriculum's final distance, stored and relabelled
                           # like the policy's own; counted in total_frames. 0 = no demonstrations
demo_baseline: auto        # the demonstrator: a kind of mmtorchrl.controllers.baselines (auto: planner in maps, steer/cone
                           # or timed in free space; dp: the dynamic-programming controller; in the square or cross channel
                           # the transport DP for targets > 10a ahead along +y, the planner otherwise)
demo_baseline_params: {}   # BaselineParams fields for the demonstrator (e.g. {translator_rule: cone}; with dp: its planner)
demo_dp:                   # with demo_baseline=dp in free space: its table (mmtorchrl.controllers.dp.DPSettings, as evaluate's
                           # dp node); null = the task's default
  objective: null          # auto (timed in timed_arrival, else arrive) | arrive | stay (sigma; grid scaled to the noise)
  half_width: null         # grid of motor-frame targets +-h a
  spacing: null            # grid spacing, a
  samples: null            # noise draws shared by all states and actions
  w_levels: null           # levels of w'
  v_levels: null           # levels of v'
  horizon: null            # untimed look-ahead, tau
  far: null                # untimed, off the grid: steer (default) | transport (the transport DP's controller)
demo_noise: 0.3            # scale of the OU noise on the demonstrator's actions (the clean action is the BC target)
demo_label: false          # true (DAgger-style): after the demonstrations the demonstrator keeps labelling the
                           # policy's own states with its clean action, so behaviour cloning (agent.bc_weight) covers
                           # every frame the policy visits, not only the demonstrator's
