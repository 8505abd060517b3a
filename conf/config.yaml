# Top-level config. Groups mirror the package: motor/ world/ task/ (mmtorchrl.physics, mmtorchrl.envs).
defaults:
  - motor: full_control
  - world: free_space
  - task: navigation
  - _self_

env:
  num_envs: 64          # motors simulated together (batch size of MotorEnv)
  lam: null             # disturbance lambda = sqrt(D_t t_c)/(v_max t_c); null -> D_t = 1.33 (lambda 0.182)
  brownian: true        # translational and rotational Brownian motion on/off
  translational_noise: null  # override brownian for translation only (null = follow brownian)
  rotational_noise: null     # override brownian for rotation only (null = follow brownian)
  max_steps: ${motor.max_steps}  # episode truncation (SPEC: 100, translator 500); null never truncates
  sensor_size: 30       # W of the oriented W x W sensor crop (>= 2)
  device: cpu           # cpu or cuda
  seed: 0               # seeds the env's generator (and everything else in train.py)
  backend: auto         # obstacle integrator on CPU: auto (numba if installed) | numba | torch
