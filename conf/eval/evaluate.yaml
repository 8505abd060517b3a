# evaluate.py: the paper's evaluation protocols (docs/EVALUATION.md) for any policies.
# (Its own config root conf/eval/, so that `experiment=` here, a protocol, never meets train.py's conf/experiment/ group.)
#   python evaluate.py experiment=free_space policies='[baseline@full_control,path/to/ckpt.pt]'
#   python evaluate.py experiment=all evaluate=tiny          # every protocol on a tiny budget
# Each experiment writes <run dir>/<experiment>/{results.json, *.csv, *.png} (+ TensorBoard).
defaults:
  - evaluate: paper     # protocol sizes: paper (Methods 5.2 defaults) | tiny (tests, smoke runs)
  - _self_

experiment: all         # all | policy_maps | steering | local | free_space | localization | channels | timed_arrival
                        # | generalisation
                        # (or a list of them)
# Controllers compared in every figure: checkpoint paths / run dirs, shipped pretrained names
# (mmtorchrl.list_pretrained()), or classical baselines baseline[:kind][@motor[_R<r>]] with kind
# auto (steer/cone in free space, geodesic planner in maps, timed in timed_arrival) | steer | cone |
# planner | timed | dp (dynamic programming, free space; mmtorchrl.controllers.dp). Default: the paper's line-up,
# full-control vs rotor R = 1, 3, 5 vs translator.
policies:
  - baseline@full_control
  - baseline@rotor_R1
  - baseline@rotor_R3
  - baseline@rotor_R5
  - baseline@translator
baseline:               # BaselineParams for every baseline; null = the tuned default (mmtorchrl/controllers/baselines.py)
  turn_gain: null       # fraction of the heading error turned within one control step (1.0)
  speed_exponent: null  # full-control: v' <= cos(heading error)^k (0.0: full speed whenever it helps)
  cone: null            # translator: propel only within +-cone rad of the target (pi/2)
  far_distance: null    # translator: beyond this distance to go any forward move helps (20 a)
  aim_radius: null      # translator, nearer: the heading must pass this close to the target ... (0.5 a)
  aim_slope: null       # ... plus this fraction of the distance to go (0.6)
  lookahead: null       # planner: waypoint this many pixels down the shortest path (5)
  wall_penalty: null    # planner: edge cost x (1 + p * max(0, 3.5 - clearance)) (0.0)
  d_hold: null          # timed full-control/translator: wait this far from the target (3.5 a)
  loiter_margin: null   # timed rotor: keep >= 1 + R + margin from the target while waiting (2.0 a)
  translator_rule: null # translator in a map: descent (tries v' through one noise-free step, keeps the best for the planner's distance to go) | cone
  pose_grid: null       # > 0: the baseline reads its position rounded to this grid in a (1 = the sensor's 1a pixel); 0: exact (0.0)
dp:                     # baseline:dp table (mmtorchrl.controllers.dp.DPSettings); null = the task's default
  objective: null       # auto (timed in timed_arrival, else arrive) | arrive | stay (sigma, e.g. for localization)
  half_width: null      # grid of motor-frame targets +-h a (30 timed, 14 otherwise)
  spacing: null         # grid spacing, a (0.4 timed, 0.25 otherwise)
  samples: null         # noise draws shared by all states and actions (48)
  w_levels: null        # levels of w' (9)
  v_levels: null        # levels of v' (5)
  horizon: null         # untimed look-ahead, tau (4)
  far: null             # untimed, off the grid: steer (the steer / cone rule, default) | transport (the transport DP's
                        # controller towards the target, mmtorchrl.controllers.dp.TransportDPPolicy)
device: cpu             # cpu | cuda: envs and policies run there
seed: 0                 # seeds every env (each protocol offsets it); same seed -> same JSON
backend: auto           # obstacle integrator on CPU: auto | numba | torch
threads: null           # torch's and numba's threads (null: their defaults, one per core; 1 beside another job, which
                        # otherwise slows both several times over; float sums may round differently)
progress: true          # tqdm progress bars over the control steps
tensorboard: true       # figures (and headline numbers) also to TensorBoard under <run dir>/tensorboard

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/evaluate/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
