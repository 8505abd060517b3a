"""Physics kernels against theory (the paper's Eqs. 1-3; units a, tau = 1/D_r)."""
import math

import pytest
import torch

from mmtorchrl.physics import (
    channel_step,
    cross_channel,
    draw_noise,
    free_space_step,
    make_motor_params,
    prepare_map,
    reference_step,
    square_channel,
)
from mmtorchrl.physics.motors import diffusivity_from_lambda, lambda_from_diffusivity


def _run_free(params, w, v, n, steps, seed=0, dtype=torch.float32):
    g = torch.Generator().manual_seed(seed)
    pose = torch.zeros(n, 3, dtype=dtype)
    theta_unwrapped = torch.zeros(n, dtype=dtype)
    out = [pose]
    th_path = [theta_unwrapped]
    for _ in range(steps):
        new = free_space_step(pose, torch.full((n,), w, dtype=dtype), torch.full((n,), v, dtype=dtype), params,
                              generator=g)
        dth = torch.remainder(new[:, 2] - pose[:, 2] + math.pi, 2 * math.pi) - math.pi
        theta_unwrapped = theta_unwrapped + dth
        pose = new
        out.append(pose)
        th_path.append(theta_unwrapped)
    return torch.stack(out, 1), torch.stack(th_path, 1)


def test_lambda_diffusivity_roundtrip():
    assert diffusivity_from_lambda(0.0) == 0.0
    assert lambda_from_diffusivity(1.33) == pytest.approx(0.1823, abs=1e-4)
    assert lambda_from_diffusivity(diffusivity_from_lambda(0.434)) == pytest.approx(0.434)
    p = make_motor_params("rotor", R=3, lam=2.0)
    assert p.D_t == pytest.approx(160.0) and p.w_max == pytest.approx(20.0 / 3)


def test_active_brownian_msd_and_rotational_decorrelation():
    """<dr^2> = 4 D_t t + 2 v^2/D_r^2 (D_r t - 1 + exp(-D_r t)) within 5%; <cos dtheta> = exp(-D_r t)."""
    p = make_motor_params("full_control")  # D_t = 1.33, D_r = 1, v = v_max = 20
    traj, th = _run_free(p, w=0.0, v=p.v_max, n=20000, steps=50, seed=1)
    v, Dt = p.v_max, p.D_t
    for k in (2, 5, 10, 20, 50):
        t = k * p.t_c
        msd = (traj[:, k, :2] ** 2).sum(-1).mean().item()
        theory = 4 * Dt * t + 2 * v * v * (t - 1 + math.exp(-t))
        assert msd == pytest.approx(theory, rel=0.05), (t, msd, theory)
        c = torch.cos(th[:, k]).mean().item()
        # sampling error of the mean of cos(dtheta) over n motors: Var = (1 + e^{-4t})/2 - e^{-2t}
        sd = math.sqrt(((1 + math.exp(-4 * t)) / 2 - math.exp(-2 * t)) / th.shape[0])
        assert abs(c - math.exp(-t)) < 4 * sd, (t, c, math.exp(-t), sd)


def test_translator_with_zero_propulsion_diffuses():
    p = make_motor_params("translator")
    traj, _ = _run_free(p, w=0.0, v=0.0, n=20000, steps=30, seed=2)
    for k in (1, 10, 30):
        t = k * p.t_c
        msd = (traj[:, k, :2] ** 2).sum(-1).mean().item()
        assert msd == pytest.approx(4 * p.D_t * t, rel=0.05)


def test_noise_free_rotor_traces_circle_of_radius_R():
    R = 3.0
    p = make_motor_params("rotor", R=R, brownian=False)
    steps = int(math.ceil(2 * math.pi * R / (p.v_max * p.t_c))) + 2  # more than one full turn
    traj, _ = _run_free(p, w=p.w_max, v=p.v_max, n=1, steps=steps, dtype=torch.float64)
    xy = traj[0, :, :2]
    centre = torch.tensor([0.0, R], dtype=torch.float64)  # theta0 = 0, turning left
    r = (xy - centre).norm(dim=-1)
    assert torch.all((r - R).abs() < 0.01 * R), r
    # and it really went all the way around the centre (angle swept > 2 pi)
    ang = torch.atan2(xy[:, 1] - R, xy[:, 0])
    dang = torch.remainder(torch.diff(ang) + math.pi, 2 * math.pi) - math.pi
    assert dang.sum() > 2 * math.pi


def test_noise_free_full_control_advances_v_max_t_c_per_step():
    p = make_motor_params("full_control", brownian=False)
    traj, _ = _run_free(p, w=0.0, v=p.v_max, n=3, steps=5, dtype=torch.float64)
    step = (traj[:, 1:, :2] - traj[:, :-1, :2]).norm(dim=-1)
    assert torch.allclose(step, torch.full_like(step, p.v_max * p.t_c), atol=1e-12)
    assert torch.allclose(traj[:, :, 1], torch.zeros_like(traj[:, :, 1]), atol=1e-12)


@pytest.mark.parametrize("motor", ["full_control", "rotor", "translator"])
def test_vectorised_free_step_equals_reference_loop(motor):
    p = make_motor_params(motor, R=2.0)
    n = 64
    g = torch.Generator().manual_seed(3)
    pose = torch.randn(n, 3, generator=g, dtype=torch.float64)
    w = (torch.rand(n, generator=g, dtype=torch.float64) * 2 - 1) * p.w_max
    v = torch.rand(n, generator=g, dtype=torch.float64) * p.v_max
    noise = draw_noise(n, p, generator=g, dtype=torch.float64)
    fast = free_space_step(pose, w, v, p, noise=noise)
    ref = reference_step(pose, w, v, p, noise)
    assert torch.allclose(fast[:, :2], ref[:, :2], atol=1e-12, rtol=0)
    dth = torch.remainder(fast[:, 2] - ref[:, 2] + math.pi, 2 * math.pi) - math.pi
    assert dth.abs().max() < 1e-12


@pytest.mark.parametrize("make", [square_channel, pytest.param(cross_channel, marks=pytest.mark.slow)])
def test_channel_numba_equals_torch_with_same_noise(make):
    omap = prepare_map(make(), sensor_size=30)
    p = make_motor_params("full_control", lam=0.5)
    n = 256
    g = torch.Generator().manual_seed(4)
    pts = omap.free_points()
    pose = torch.cat([pts[torch.randint(len(pts), (n,), generator=g)],
                      (torch.rand(n, 1, generator=g) * 2 - 1) * math.pi], 1).double()
    w = (torch.rand(n, generator=g, dtype=torch.float64) * 2 - 1) * p.w_max
    v = torch.full((n,), p.v_max, dtype=torch.float64)
    for _ in range(5):
        noise = draw_noise(n, p, generator=g, dtype=torch.float64)
        a = channel_step(pose, w, v, p, omap, noise=noise, backend="numba")
        b = channel_step(pose, w, v, p, omap, noise=noise, backend="torch")
        assert torch.allclose(a, b, atol=1e-9, rtol=0), (a - b).abs().max()
        pose = a


def test_channel_far_from_walls_equals_free_space():
    """Beyond the 2.5a cut-off the force is exactly zero: a channel step far from obstacles is a free step."""
    import numpy as np

    grid = np.zeros((60, 60), dtype=np.uint8)
    grid[0, :] = 1
    omap = prepare_map(grid, sensor_size=4)
    p = make_motor_params("full_control", brownian=False)
    pose = torch.tensor([[30.0, 10.0, 0.3]], dtype=torch.float64)
    w = torch.tensor([1.0], dtype=torch.float64)
    v = torch.tensor([20.0], dtype=torch.float64)
    noise = torch.zeros(1, 100, 3, dtype=torch.float64)
    for backend in ("numba", "torch"):
        a = channel_step(pose, w, v, p, omap, noise=noise, backend=backend)
        assert torch.allclose(a, free_space_step(pose, w, v, p, noise=noise), atol=1e-12)


def test_obstacle_force_is_repulsive_and_follows_eq7():
    import numpy as np

    from mmtorchrl.physics.obstacles import B_PP, KAPPA, obstacle_force

    grid = np.zeros((20, 20), dtype=np.uint8)
    grid[10, 10] = 1
    omap = prepare_map(grid, sensor_size=4)
    for r in (2.0, 2.05, 2.2):
        f = obstacle_force(omap, torch.tensor([[10.0 + r, 10.0]], dtype=torch.float64))
        assert f[0, 0] > 0 and abs(f[0, 1]) < 1e-12  # pushes away (+x)
        assert f[0, 0].item() == pytest.approx(B_PP * KAPPA * math.exp(-KAPPA * (r - 2.0)), rel=1e-9)
    assert obstacle_force(omap, torch.tensor([[12.6, 10.0]], dtype=torch.float64)).abs().max() == 0  # beyond cut-off
