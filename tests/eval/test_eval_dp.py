"""The DP in the evaluation layer: the transport ceiling check (mmtorchrl.eval.dp_check) and
evaluate's dp settings reaching baseline:dp policies."""
import math

import pytest
import torch

from mmtorchrl import ConfigError
from mmtorchrl.controllers.dp import DPSettings
from mmtorchrl.envs import MotorEnv


def test_transport_dp_ceiling_noise_free_is_one_and_with_noise_matches_its_controller():
    from mmtorchrl.controllers.dp import TransportDP
    from mmtorchrl.eval.dp_check import transport_check
    from mmtorchrl.physics.motors import make_motor_params

    quiet = TransportDP(make_motor_params("full_control", brownian=False), "full_control",
                        DPSettings(samples=1, w_levels=21, v_levels=3), phis=120)
    assert quiet.ceiling == pytest.approx(1.0, abs=1e-6)  # face the target, full speed: 2a per step
    assert torch.allclose(quiet.action(torch.zeros(1)), torch.tensor([[0.0, 1.0]]), atol=1e-6)
    dp, achieved, ci = transport_check("rotor", 1.0, DPSettings(samples=512, w_levels=21), runs=64, duration=20.0)
    assert 0.8 < dp.ceiling < 1.0
    assert achieved == pytest.approx(dp.ceiling, abs=0.02)  # the model is the env's step


def test_evaluate_passes_dp_settings_to_baseline_dp():
    from mmtorchrl.eval.protocols import resolve_policies

    (entry,) = resolve_policies(["baseline:dp@full_control"], dp_params=dict(objective="stay", half_width=3.0,
                                                                             spacing=0.5, samples=4))
    assert entry.label == "full-control (DP)"
    env = MotorEnv(motor="full_control", task="localization", num_envs=2)
    pol = entry.make(env)
    assert pol.table.stay and pol.table.s.half_width == 3.0 and pol.table.s.spacing == 0.5
    # "stay" alone: the grid follows the env's noise (diffusion per step l = sqrt(2 D_t t_c))
    (entry,) = resolve_policies(["baseline:dp@rotor_R1"], dp_params=dict(objective="stay", samples=4))
    quiet = MotorEnv(motor="rotor", R=1.0, task="localization", num_envs=1, lam=0.05)
    ell = math.sqrt(2 * quiet.params.D_t * quiet.params.t_c)
    assert ell < 0.5 and entry.make(quiet).table.s.half_width == 6.0
    loud = DPSettings.stay(MotorEnv(motor="rotor", R=1.0, num_envs=1, lam=1.939).params)
    assert loud.half_width == pytest.approx(12 * math.sqrt(2 * 1.939 ** 2 * 400 * 0.1 * 0.1), rel=1e-6)
    with pytest.raises(ConfigError, match="dp: unknown"):
        resolve_policies(["baseline:dp@rotor_R5"], dp_params=dict(grid=1.0))
