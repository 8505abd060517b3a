# Top-level config. Groups mirror the package: motor/ world/ task/ (mmtorchrl.physics, mmtorchrl.envs).
defaults:
  - motor: full_control
  - world: free_space
  - task: navigation
  - agent: ddpg          # agent/: networks, loss (ddpg | td3), optimizer, OU noise (mmtorchrl.agents)
  - replay: prioritized_her  # replay/: prioritized replay + hindsight relabelling
  - collector: default   # collector/: frames per batch, updates per batch, training length
  - imitation: none      # imitation/: demonstrations, demonstrator labels and behaviour cloning of a classical controller
  - _self_
  - experiment: null     # experiment/: the recipes of the shipped policies (python train.py experiment=free_full_control)

env:
  num_envs: 64          # motors simulated together (batch size of MotorEnv)
  lam: null             # disturbance lambda = sqrt(D_t t_c)/(v_max t_c); null -> D_t = 1.33 (lambda 0.182)
  brownian: true        # translational and rotational Brownian motion on/off
  translational_noise: null  # override brownian for translation only (null = follow brownian)
  rotational_noise: null     # override brownian for rotation only (null = follow brownian)
  max_steps: ${motor.max_steps}  # episode truncation (100, translator 500); null never truncates
  sensor_size: 30       # W of the oriented W x W sensor crop (>= 2)
  device: cpu           # cpu or cuda
  seed: 0               # seeds the env's generator (and everything else in train.py)
  min_target_distance: null  # smallest start-target distance of training episodes (null = task.threshold)
  backend: auto         # obstacle integrator on CPU: auto (numba if installed) | numba | torch

# Training loop (train.py -> mmtorchrl.agents.trainer): curriculum, evaluation, logging, checkpoints.
train:
  threads: 1              # torch.set_num_threads (1 is fastest for the mlp and on a shared machine; null = all cores)
  curriculum:             # the paper's Eq. 8 (sign corrected): D(k) = S_m (T_e + (T_s - T_e) exp(-k / T_d)), k in episodes
    enabled: true         # false: targets at up to S_m T_e from the start
    T_s: 0.1              # initial threshold (Table 1)
    T_e: 1.0              # final threshold (Table 1)
    T_d: ${motor.curriculum_T_d}  # decay in finished episodes (conf/motor/*.yaml: 1000, translator 4000)
  eval:                   # deterministic policy on a fixed, seeded set of start/target pairs
    every_frames: 50000   # evaluate every this many frames (0 = only at the end); always at the end
    num_episodes: 100     # size of the evaluation set (0 = no evaluation)
    seed: 12345           # seed of the evaluation set and of its Brownian noise
    maps_seed: null       # world=random: the evaluation set's generated maps are seeds maps_seed .. + world.maps - 1
                          # (null: the training maps; 10000: the validation split, whose maps the benchmark counts as unseen)
    max_distance: null    # largest start-target distance; null = S_m T_e (the curriculum's end)
    min_distance: null    # smallest start-target distance; null = the arrival threshold (= max_distance: one fixed distance)
    criterion: success    # best.pt: success (ties: faster mean arrival) | window (timed arrival: the fraction arriving
                          # within [T_c, T_c + window], the protocol's in_window; ties: success, then arrival)
    window: 1.0           # timed arrival: width of that window in tau (eval/window_rate); keep it equal to
                          # evaluate.timed_arrival.window (conf/eval/evaluate/paper.yaml) to select for the protocol
    target_actor: true    # also evaluate the loss's target actor (eval_target/ in TensorBoard); best.pt = best of both
    transport_runs: 32    # free space: eval/transport, motors run 20 tau towards (1000, 0) at each evaluation (0 = off)
  logger:                 # through TorchRL's loggers (mmtorchrl/agents/loggers.py)
    backend: tensorboard  # tensorboard: <run dir>/tb (train/, eval/, time/ scalars, config, hparams, policy map; what
                          # `python -m mmtorchrl.cli.runlog` and the learning curve read) | csv: <run dir>/csv/scalars/
                          # | wandb (pip install -e ".[wandb]"; WANDB_MODE=offline) | mlflow (".[mlflow]": <run dir>/mlruns)
                          # | none
    project: mmtorchrl    # wandb project / mlflow experiment name
    progress: true        # tqdm progress bar with frames, success rate and speed
  checkpoint:
    every_frames: 50000   # write checkpoints/last.pt every this many frames (and at the end); best.pt at each best eval
    save_replay: true     # include the replay buffer in last.pt (resume then continues with the same memory)

ship:                     # how `python -m mmtorchrl.cli.ship <run>/checkpoints/best.pt <name>` exports this run's policy
  actor: online           # online: the actor the run evaluated | target: the loss's Polyak-averaged target actor (agent.tau)
                          # | best: the one that won best.pt's evaluation (train.eval.target_actor; else online)
  mirror: false           # true: exported mirror-symmetric (each action the mean over the observation and its mirror image)

resume: null              # path to a checkpoint (or its run dir) to continue training from

hydra:
  callbacks:
    sweep_table:          # a sweep (-m) ends with the table of its runs (mmtorchrl/cli/sweep.py)
      _target_: mmtorchrl.cli.sweep.SweepTable
  run:                    # one run: outputs/<motor>_R<R>_lam<lambda>_<world>_<task>_seed<seed>/<time> (a map file: <world> = map_<its stem>)
    dir: outputs/${motor.name}_R${motor.R}_lam${env.lam}_${world_tag:${world.name}}_${task.name}_seed${env.seed}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:                  # -m: outputs/multirun/<time>/<job>_<motor>_R<R>_lam<lambda>_<world>_<task>_seed<seed>
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    # the job number keeps runs apart when the sweep varies something the name does not show
    # (replay.her_ratio=0.8,0.9): without it they would share one folder and overwrite each other
    subdir: ${hydra.job.num}_${motor.name}_R${motor.R}_lam${env.lam}_${world_tag:${world.name}}_${task.name}_seed${env.seed}
