# One machine, several training runs at once: hydra-joblib-launcher (a core dependency).
#   python train.py -m hydra/launcher=local motor=rotor motor.R=1,3,5 env.lam=0.194,0.434 train.threads=1
# Extends the plugin's `joblib` schema (hydra_plugins.hydra_joblib_launcher.config.JobLibLauncherConf);
# any of its fields can be overridden as hydra.launcher.<field>=... on the command line.
defaults:
  - joblib
  - _self_

n_jobs: 2             # runs in parallel on this machine (-1 = one per CPU); keep n_jobs x train.threads <= cores
prefer: processes     # one process per run (torch, numba and the collector are not thread-safe across runs)
verbose: 0            # > 0: joblib prints progress of the sweep
timeout: null         # per-run limit for the loky backend (null = none)
