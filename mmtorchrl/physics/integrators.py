"""Euler-Maruyama integration of one control step (100 substeps of dt = t_c/100).

Per substep k (theta_k is the orientation at the start of the substep):
    r_{k+1}     = r_k + mobility F(r_k) dt + v n(theta_k) dt + sigma_r xi_r
    theta_{k+1} = theta_k + w dt + sigma_theta xi_theta

In free space F = 0 and the 100 substeps are independent given the noise, so the whole control
step is a cumulative sum over pre-drawn noise (`free_space_step`), not a Python loop.

Noise layout used by every kernel here: `noise` has shape (N, S, 3) of standard normals,
[..., 0:2] translational (x, y), [..., 2] rotational. Kernels scale it by sigma_r / sigma_theta.
"""
from __future__ import annotations

import math

import torch

from mmtorchrl.physics.motors import MotorParams

TWO_PI = 2.0 * math.pi


def wrap_angle(theta: torch.Tensor) -> torch.Tensor:
    """Map angles to [-pi, pi)."""
    return torch.remainder(theta + math.pi, TWO_PI) - math.pi


def standard_normal(*shape, generator=None, device=None, dtype=torch.float32) -> torch.Tensor:
    """Standard normals of `shape` via in-place `Tensor.normal_`: the same numbers as `torch.randn`
    with the same generator, 1.0-1.3x faster in a quick check on this CPU. The random numbers are what
    bounds the free-space step (100 per motor and control step)."""
    return torch.empty(shape, device=device, dtype=dtype).normal_(generator=generator)


def draw_noise(n: int, params: MotorParams, generator=None, device=None, dtype=torch.float32):
    """Standard-normal noise (N, S, 3) for one control step."""
    return standard_normal(n, params.n_substeps, 3, generator=generator, device=device, dtype=dtype)


def orientation_path(theta0: torch.Tensor, w: torch.Tensor, params: MotorParams, xi_theta: torch.Tensor):
    """Orientation at the start of every substep, (N, S), and at the end of the step, (N,).

    xi_theta: (N, S) standard normals (ignored when rotational noise is off).
    """
    drift = (w * params.dt).unsqueeze(-1)
    if params.rotational_noise:
        dth = torch.addcmul(drift, xi_theta, torch.full_like(drift, params.sigma_theta))
    else:
        dth = drift.expand_as(xi_theta).contiguous()
    cum = torch.cumsum(dth, dim=-1)
    theta_end = theta0 + cum[..., -1]
    theta_start = (cum - dth).add_(theta0.unsqueeze(-1))  # sum of the increments before substep k
    return theta_start, theta_end


def free_space_step(
    pose: torch.Tensor,
    w: torch.Tensor,
    v: torch.Tensor,
    params: MotorParams,
    noise: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """One control step in free space, vectorised over the substeps. pose (N, 3) -> (N, 3).

    With `noise` given, the result equals `reference_step` fed the same noise (up to float
    summation order). Without it, the translational noise of the 100 substeps is drawn directly
    as its sum, N(0, 2 D_t t_c) per axis: the same distribution, 1/50 of the random numbers.
    """
    n = pose.shape[0]
    S = params.n_substeps
    if noise is None:
        xi_theta = (
            standard_normal(n, S, generator=generator, device=pose.device, dtype=pose.dtype)
            if params.rotational_noise
            else torch.zeros(n, S, device=pose.device, dtype=pose.dtype)
        )
        xi_r_sum = standard_normal(n, 2, generator=generator, device=pose.device, dtype=pose.dtype) * math.sqrt(S)
    else:
        xi_theta = noise[..., 2]
        xi_r_sum = noise[..., :2].sum(dim=1)
    theta_start, theta_end = orientation_path(pose[:, 2], w, params, xi_theta)
    step = (v * params.dt).unsqueeze(-1)
    dx = (step * torch.cos(theta_start)).sum(-1)
    dy = (step * torch.sin(theta_start)).sum(-1)
    if params.translational_noise:
        dx = dx + params.sigma_r * xi_r_sum[:, 0]
        dy = dy + params.sigma_r * xi_r_sum[:, 1]
    return torch.stack([pose[:, 0] + dx, pose[:, 1] + dy, wrap_angle(theta_end)], dim=-1)


def free_space_path(pose: torch.Tensor, w: torch.Tensor, v: torch.Tensor, params: MotorParams, noise: torch.Tensor):
    """Free-space positions at every substep boundary, (N, S+1, 2), plus the final orientation (N,)."""
    theta_start, theta_end = orientation_path(pose[:, 2], w, params, noise[..., 2])
    step = (v * params.dt).unsqueeze(-1)
    d = torch.stack([step * torch.cos(theta_start), step * torch.sin(theta_start)], dim=-1)
    if params.translational_noise:
        d = d + params.sigma_r * noise[..., :2]
    xy = torch.cat([pose[:, None, :2], pose[:, None, :2] + torch.cumsum(d, dim=1)], dim=1)
    return xy, theta_end


def reference_step(
    pose: torch.Tensor,
    w: torch.Tensor,
    v: torch.Tensor,
    params: MotorParams,
    noise: torch.Tensor,
    force_fn=None,
) -> torch.Tensor:
    """Naive per-substep Euler-Maruyama loop: the reference the fast kernels are tested against.

    force_fn(xy (N, 2)) -> F (N, 2) in kT/a, or None in free space.
    """
    x, y, th = pose[:, 0].clone(), pose[:, 1].clone(), pose[:, 2].clone()
    for k in range(params.n_substeps):
        fx = fy = 0.0
        if force_fn is not None:
            f = force_fn(torch.stack([x, y], -1))
            fx, fy = params.mobility * f[:, 0] * params.dt, params.mobility * f[:, 1] * params.dt
        x = x + fx + v * torch.cos(th) * params.dt
        y = y + fy + v * torch.sin(th) * params.dt
        if params.translational_noise:
            x = x + params.sigma_r * noise[:, k, 0]
            y = y + params.sigma_r * noise[:, k, 1]
        th = th + w * params.dt
        if params.rotational_noise:
            th = th + params.sigma_theta * noise[:, k, 2]
    return torch.stack([x, y, wrap_angle(th)], dim=-1)
