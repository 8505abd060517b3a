# Imitation of a classical controller (mmtorchrl/agents/imitation.py), off: every field below at its "off" value.
# The other files of this group start from this one; each key can also be set on the command line
# (python train.py imitation.frames=100000 imitation.bc_weight=5).
frames: 0                  # frames first collected by the demonstrator at the curriculum's final distance, stored and
                           # relabelled like the policy's own; counted in collector.total_frames. 0 = no demonstrations
demonstrator: auto         # a kind of mmtorchrl.controllers.baselines (auto: the geodesic planner in maps, the steering
                           # rules or the timed controller in free space; dp: the dynamic-programming controller; in the
                           # square or cross channel the transport DP for targets > 10a ahead along +y, the planner nearer)
demonstrator_params: {}    # BaselineParams fields for the demonstrator (e.g. {translator_rule: cone}; with dp: its planner)
dp:                        # with demonstrator=dp in free space: its table (mmtorchrl.controllers.dp.DPSettings, as
                           # evaluate's dp node); null = the task's default
  objective: null          # auto (timed in timed_arrival, else arrive) | arrive | stay (sigma; grid scaled to the noise)
  half_width: null         # grid of motor-frame targets +-h a
  spacing: null            # grid spacing, a
  samples: null            # noise draws shared by all states and actions
  w_levels: null           # levels of w'
  v_levels: null           # levels of v'
  horizon: null            # untimed look-ahead, tau
  far: null                # untimed, off the grid: steer (default) | transport (the transport DP's controller)
noise: 0.3                 # scale of the OU noise on the demonstrator's actions (its clean action is the BC target)
label: false               # true (DAgger-style): after the demonstrations the demonstrator labels the policy's own states
                           # with its clean action, so behaviour cloning covers every frame the policy visits
bc_weight: 0.0             # weight of behaviour cloning towards the demonstrator's clean actions, added to the actor
                           # loss (TD3+BC style); needs frames > 0 or label=true
bc_capacity: 0             # >0: behaviour cloning draws its own uniform batch of agent.batch_size from a buffer of this
                           # many labelled real transitions (no hindsight copies); 0: from the labelled real transitions
                           # inside the replay's batch (about 1 in 5 with replay.her_ratio 0.8)
pretrain_updates: 0        # >0: when the demonstrations are in, this many pure behaviour-cloning steps of the actor on
                           # bc_capacity's buffer (batch_size, lr_actor), then the target actor := the actor and an
                           # evaluation, before the policy's own frames; needs frames, bc_weight and bc_capacity > 0
