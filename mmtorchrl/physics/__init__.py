"""Pure tensor-in/tensor-out physics kernels: motors, integrators, obstacle forces, maps, sensor."""
from .integrators import draw_noise, free_space_path, free_space_step, reference_step, wrap_angle
from .maps import CONTACT, CUTOFF, ObstacleMap, cross_channel, load_map, prepare_map, square_channel, validate_map
from .motors import (
    ACTION_DIMS,
    ACTION_HIGH,
    ACTION_LOW,
    DEFAULT_D_T,
    MOTOR_TYPES,
    ConfigError,
    MotorParams,
    action_to_controls,
    diffusivity_from_lambda,
    lambda_from_diffusivity,
    make_motor_params,
    mirror_action,
)
from .obstacles import channel_step, is_valid_position, obstacle_force, obstacle_substeps_torch, wall_violations
from .sensor import local_target, sensor_crop
