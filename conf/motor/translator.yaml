# Motor type (SPEC Eqs. 1-3); see mmtorchrl/physics/motors.py.
name: translator
R: 1.0            # turning radius in a, w_max = v_max / R (unused: a translator does not steer (w = 0))
max_steps: 500   # SPEC maxStep for this motor type
