"""Pure tensor-in/tensor-out physics kernels: motors, integrators, obstacle forces, maps, sensor."""
from mmtorchrl._lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(["draw_noise", "free_space_path", "free_space_step", "reference_step", "wrap_angle"],
                    "mmtorchrl.physics.integrators"),
    **dict.fromkeys(["CONTACT", "CUTOFF", "ObstacleMap", "cross_channel", "load_map", "prepare_map", "square_channel",
                     "validate_map"], "mmtorchrl.physics.maps"),
    **dict.fromkeys(["ACTION_DIMS", "ACTION_HIGH", "ACTION_LOW", "DEFAULT_D_T", "MOTOR_TYPES", "MotorParams",
                     "action_to_controls", "diffusivity_from_lambda", "lambda_from_diffusivity", "make_motor_params",
                     "mirror_action"], "mmtorchrl.physics.motors"),
    **dict.fromkeys(["channel_step", "is_valid_position", "obstacle_force", "obstacle_substeps_torch", "wall_violations"],
                    "mmtorchrl.physics.obstacles"),
    **dict.fromkeys(["local_target", "sensor_crop"], "mmtorchrl.physics.sensor"),
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = list(_EXPORTS)
