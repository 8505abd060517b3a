# Motor type (the paper's Eqs. 1-3); see mmtorchrl/physics/motors.py.
name: translator
R: 1.0            # turning radius in a, w_max = v_max / R (unused: a translator does not steer (w = 0))
max_steps: 500   # the paper's maxStep for this motor type
curriculum_T_d: 4000  # train.curriculum.T_d, in finished episodes: the paper's 20000 scaled down 5x for CPU budgets
total_frames: 1200000  # collector.total_frames: the translator learns 4x slower (500-step episodes, a 4x slower curriculum)
