# Motor type (the paper's Eqs. 1-3); see mmtorchrl/physics/motors.py.
name: full_control
R: 1.0            # turning radius in a, w_max = v_max / R (full-control default R = 1)
max_steps: 100   # the paper's maxStep for this motor type
curriculum_T_d: 1000  # train.curriculum.T_d, in finished episodes: the paper's 5000 scaled down 5x for CPU budgets
total_frames: 300000  # collector.total_frames: the training length of a run of this motor (a few minutes on a CPU)
