# evaluate.py: the paper's evaluation protocols (SPEC 'Evaluation protocols') for any policies.
#   python evaluate.py experiment=free_space policies='[baseline@full_control,path/to/ckpt.pt]'
#   python evaluate.py experiment=all evaluate=tiny          # every protocol on a tiny budget
# Each experiment writes <run dir>/<experiment>/{results.json, *.csv, *.png} (+ TensorBoard).
defaults:
  - evaluate: paper     # protocol sizes: paper (Methods 5.2 defaults) | tiny (tests, smoke runs)
  - _self_

experiment: all         # all | policy_maps | local | free_space | localization | channels | timed_arrival
                        # (or a list of them)
# Controllers compared in every figure: checkpoint paths / run dirs, shipped pretrained names
# (mmtorchrl.list_pretrained()), or classical baselines baseline[:kind][@motor[_R<r>]] with kind
# auto (steer/cone in free space, geodesic planner in maps, timed in timed_arrival) | steer | cone |
# planner | timed. Default: the paper's line-up, full-control vs rotor R = 1, 3, 5 vs translator.
policies:
  - baseline@full_control
  - baseline@rotor_R1
  - baseline@rotor_R3
  - baseline@rotor_R5
  - baseline@translator
baseline: {}            # overrides of BaselineParams for every baseline, e.g. {cone: 1.2, lookahead: 6}
device: cpu             # cpu | cuda: envs and policies run there
seed: 0                 # seeds every env (each protocol offsets it); same seed -> same JSON
backend: auto           # obstacle integrator on CPU: auto | numba | torch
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
