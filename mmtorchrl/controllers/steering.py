"""Steering rules in the motor frame: turn towards a point and propel only as far as helps (the steer and cone controllers, and every controller's fallback)."""
from __future__ import annotations

import torch

from mmtorchrl.controllers.params import BaselineParams


def heading_error(local: torch.Tensor) -> torch.Tensor:
    """Angle of a motor-frame vector (forward, left) from the heading, in (-pi, pi]."""
    return torch.atan2(local[..., 1], local[..., 0])


def to_motor_frame(pose: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
    """Global points xy (N, 2) in the motor frame (forward, left), not projected."""
    d = xy - pose[:, :2]
    c, s = torch.cos(pose[:, 2]), torch.sin(pose[:, 2])
    return torch.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], -1)


def ray_travel(local: torch.Tensor, d_stop) -> torch.Tensor:
    """Distance to travel along the heading to stop on the circle of radius d_stop around the
    target (or at the closest approach when the ray misses that circle); 0 if the target is behind."""
    fwd, lat = local[..., 0], local[..., 1]
    d_stop = torch.as_tensor(d_stop, dtype=local.dtype, device=local.device)
    inside = (d_stop * d_stop - lat * lat).clamp(min=0).sqrt()
    return (fwd - inside).clamp(min=0)


def steer_full_control(local, params: BaselineParams, turn: float, step: float, d_stop=0.0):
    """(w', v') turning towards the motor-frame target `local`; turn = w_max t_c, step = v_max t_c."""
    phi = heading_error(local)
    w = (params.turn_gain * phi / turn).clamp(-1, 1)
    cos = torch.cos(phi).clamp(min=0)
    v = torch.minimum(cos.pow(params.speed_exponent), ray_travel(local, d_stop) / step).clamp(0, 1)
    return torch.stack([w, v], -1)


def steer_rotor(local, params: BaselineParams, turn: float):
    """w' turning towards the motor-frame target `local`; turn = w_max t_c."""
    phi = heading_error(local)
    return (params.turn_gain * phi / turn).clamp(-1, 1)[:, None]


def cone_translator(local, params: BaselineParams, step: float, d_stop=0.0, to_go=None):
    """v' for a translator: far from the target (to_go > far_distance) propel whenever the target
    lies within the cone; nearer, only when the heading passes within aim_radius + aim_slope *
    to_go of it (a sloppy shot near the target costs a long wait for the next orientation)."""
    phi = heading_error(local)
    to_go = local.norm(dim=-1) if to_go is None else to_go
    accurate = local[..., 1].abs() < params.aim_radius + params.aim_slope * to_go
    go = (phi.abs() < params.cone) & ((to_go > params.far_distance) | accurate)
    v = torch.where(go, ray_travel(local, d_stop) / step, torch.zeros_like(phi)).clamp(0, 1)
    return v[:, None]
