"""Motors driven at walls never end up inside an obstacle or beyond a wall, never NaN/inf."""
import math

import numpy as np
import pytest
import torch

from mmtorchrl.physics import channel_step, cross_channel, make_motor_params, prepare_map, square_channel
from mmtorchrl.physics.maps import CONTACT
from mmtorchrl.physics.obstacles import CONTACT_TOL


def _check_valid(omap, pose):
    assert torch.isfinite(pose).all()
    grid = omap.grid
    H, W = grid.shape
    x, y = pose[:, 0], pose[:, 1]
    yw = torch.remainder(y, W) if omap.periodic else y
    assert ((x >= -0.5) & (x < H - 0.5)).all(), "motor left the map across a wall"
    if not omap.periodic:
        assert ((yw >= -0.5) & (yw < W - 0.5)).all()
    ci = torch.floor(x + 0.5).long()
    cj = torch.floor(yw + 0.5).long().clamp(0, W - 1)
    assert (grid[ci, cj] == 0).all(), "motor centre inside an obstacle pixel"
    # independent brute-force distance to every obstacle pixel centre near the motor
    obs = torch.nonzero(torch.as_tensor(grid)).double()
    d = torch.cdist(torch.stack([x, yw], -1).double(), obs).min(dim=1).values
    if not omap.periodic:
        assert (d >= CONTACT - CONTACT_TOL - 1e-6).all(), d.min()


@pytest.mark.parametrize("make", [square_channel, cross_channel], ids=["square", "cross"])
@pytest.mark.parametrize("lam", [0.18, 1.0, 2.0])
def test_motors_driven_at_walls_stay_outside_obstacles(make, lam):
    """1000 motors x 100 control steps = 1e5 motor-steps, full speed with random steering, so
    motors keep hitting walls and obstacle corners (numba backend, the CPU default)."""
    omap = prepare_map(make(), sensor_size=30)
    p = make_motor_params("full_control", lam=lam)
    g = torch.Generator().manual_seed(int(lam * 100))
    n = 1000
    pts = omap.free_points()
    pose = torch.cat([pts[torch.randint(len(pts), (n,), generator=g)],
                      (torch.rand(n, 1, generator=g) * 2 - 1) * math.pi], 1)
    v = torch.full((n,), p.v_max)
    contacts = 0
    for _ in range(100):
        w = (torch.rand(n, generator=g) * 2 - 1) * p.w_max
        pose = channel_step(pose, w, v, p, omap, generator=g)
        contacts += int((omap.clearance_at(pose[:, :2]) < 2.3).sum())
        _check_valid(omap, pose)
    assert contacts > 1000  # the test really drove motors into the walls


@pytest.mark.parametrize("lam", [0.18, 2.0])
def test_torch_backend_also_keeps_motors_out(lam):
    omap = prepare_map(square_channel(), sensor_size=30)
    p = make_motor_params("rotor", R=1.0, lam=lam)
    g = torch.Generator().manual_seed(7)
    n = 200
    pts = omap.free_points()
    pose = torch.cat([pts[torch.randint(len(pts), (n,), generator=g)], torch.zeros(n, 1)], 1)
    for _ in range(20):
        w = (torch.rand(n, generator=g) * 2 - 1) * p.w_max
        pose = channel_step(pose, w, torch.full((n,), p.v_max), p, omap, generator=g, backend="torch")
        _check_valid(omap, pose)


def test_periodic_channel_runs_past_one_period_and_stays_valid():
    omap = prepare_map(square_channel(periodic=True), periodic=True, sensor_size=30)
    p = make_motor_params("full_control", lam=1.0)
    g = torch.Generator().manual_seed(8)
    n = 300
    # columns 27-33 are open across the whole channel: start there, at the period boundary
    pose = torch.tensor([[14.0, 30.0, 0.0]]).repeat(n, 1)
    pose[:, 2] = (torch.rand(n, generator=g) * 2 - 1) * math.pi
    for _ in range(150):
        w = (torch.rand(n, generator=g) * 2 - 1) * p.w_max
        pose = channel_step(pose, w, torch.full((n,), p.v_max), p, omap, generator=g)
        _check_valid(omap, pose)
    # motors crossed into the neighbouring periods (beyond the stored 32 columns, both ways)
    assert pose[:, 1].max() > 36 and pose[:, 1].min() < 26


def test_thin_user_map_walls_hold_at_high_noise():
    """A one-pixel line (x = 20, y = 5..34) at lambda = 2: translators pushed at it from x = 15
    must never jump through it within a control step (checked every step, not only at the end)."""
    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[20, 5:35] = 1  # a one-pixel line
    omap = prepare_map(grid, sensor_size=10)
    p = make_motor_params("translator", lam=2.0)
    g = torch.Generator().manual_seed(9)
    n = 500
    pose = torch.tensor([[15.0, 20.0, 0.0]]).repeat(n, 1)
    tunnelled = pressed = 0
    for _ in range(50):
        before = pose
        pose = channel_step(pose, torch.zeros(n), torch.full((n,), p.v_max), p, omap, generator=g)
        _check_valid(omap, pose)
        # both ends of the step well inside the line's span (it blocks y in [3, 36]): going around
        # its end and back within one step would take > 12a sideways
        inside = (before[:, 1] > 10) & (before[:, 1] < 30) & (pose[:, 1] > 10) & (pose[:, 1] < 30)
        tunnelled += int((inside & ((before[:, 0] < 20) != (pose[:, 0] < 20))).sum())
        pressed += int((inside & (pose[:, 0] > 17.5)).sum())
    assert tunnelled == 0
    assert pressed > 1000  # the motors really were pushed against the line


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_channel_step_equals_the_per_substep_eq7_reference_near_a_wall(backend):
    """Motors 2.03-2.45a from the side wall's pixel centres (inside the 2.5a cut-off, no contact),
    moving along it: `channel_step` equals the naive per-substep Euler loop with Eq. 7 as its force
    (`reference_step(force_fn=obstacle_force)`), and the force really pushed them off the wall."""
    from mmtorchrl.physics import obstacle_force
    from mmtorchrl.physics.integrators import reference_step

    omap = prepare_map(square_channel(), sensor_size=30)
    p = make_motor_params("full_control", translational_noise=False, rotational_noise=False)
    n = 8
    x0 = torch.linspace(3.03, 3.45, n, dtype=torch.float64)  # wall pixel centres at x = 1 (rows 0-1)
    pose = torch.stack([x0, torch.full((n,), 15.0, dtype=torch.float64),
                        torch.linspace(math.pi / 2 - 0.05, math.pi / 2 + 0.05, n, dtype=torch.float64)], -1)
    w = torch.linspace(-0.5, 0.5, n, dtype=torch.float64) * p.w_max * 0.1
    v = torch.full((n,), p.v_max, dtype=torch.float64)
    noise = torch.zeros(n, p.n_substeps, 3, dtype=torch.float64)
    fast = channel_step(pose, w, v, p, omap, noise=noise, backend=backend)
    ref = reference_step(pose, w, v, p, noise, force_fn=lambda xy: obstacle_force(omap, xy))
    assert torch.allclose(fast, ref, atol=1e-9, rtol=0), (fast - ref).abs().max()
    free = reference_step(pose, w, v, p, noise)  # the same motion without the wall
    push = fast[:, 0] - free[:, 0]
    assert (push >= -1e-12).all() and push[0] > 0.05  # pushed away from the wall (+x), most at 2.03a


@pytest.mark.parametrize("backend", ["torch", "numba"])
@pytest.mark.parametrize("thick", [1, 2])
def test_a_kick_past_a_wall_pixel_centre_never_ends_beyond_the_wall(backend, thick):
    """A motor in contact with a wall (x = 18, pixel centres from x = 20) kicked towards it in one
    substep by 2.2-3.9a, past the centre of the pixels it then overlaps: the hard-core projection
    must not push it out on the far side (it used to: a 2.5a kick through a one-pixel line landed at
    x = 22.5, a ~4-sigma event per substep at lambda = 2). Kicks of 4.5a+ land clear of the line's
    pixels (a > 7-sigma event at lambda = 2) and are not this test's concern."""
    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[20:20 + thick, 5:35] = 1
    omap = prepare_map(grid, sensor_size=10)
    p = make_motor_params("full_control", lam=2.0, rotational_noise=False)
    kicks = torch.linspace(2.2, 3.9, 18, dtype=torch.float64)
    n = kicks.numel()
    pose = torch.tensor([[18.0, 20.0, 0.0]], dtype=torch.float64).repeat(n, 1)
    noise = torch.zeros(n, p.n_substeps, 3, dtype=torch.float64)
    noise[:, 0, 0] = kicks / p.sigma_r  # the first substep's kick along +x, nothing else
    zero = torch.zeros(n, dtype=torch.float64)
    out = channel_step(pose, zero, zero, p, omap, noise=noise, backend=backend)
    _check_valid(omap, out)
    assert (out[:, 0] < 20).all(), out[:, 0]


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_a_motor_driven_obliquely_into_a_wall_slides_along_it(backend):
    """The tunnelling guard rejects only candidates past a pixel centre: a noise-free motor driven
    at 0.3-1.2 rad into a straight wall stays at the wall and slides along it by at least
    0.9 v t_c sin(heading) (a rejected substep would stall it; the row of pixel spheres is
    corrugated, so the slide is not exactly that)."""
    grid = np.zeros((40, 60), dtype=np.uint8)
    grid[20:22, :] = 1
    omap = prepare_map(grid, sensor_size=10)
    p = make_motor_params("full_control", translational_noise=False, rotational_noise=False)
    heading = torch.linspace(0.3, 1.2, 4, dtype=torch.float64)  # 0 = straight into the wall (+x)
    n = heading.numel()
    pose = torch.stack([torch.full((n,), 18.0, dtype=torch.float64), torch.full((n,), 20.0, dtype=torch.float64),
                        heading], -1)
    out = channel_step(pose, torch.zeros(n, dtype=torch.float64), torch.full((n,), p.v_max, dtype=torch.float64), p,
                       omap, noise=torch.zeros(n, p.n_substeps, 3, dtype=torch.float64), backend=backend)
    _check_valid(omap, out)
    assert ((out[:, 0] > 17.9) & (out[:, 0] < 18.0)).all(), out  # at the wall (Eq. 7 holds it just off contact)
    assert (out[:, 1] - 20.0 >= 0.9 * p.v_max * p.t_c * torch.sin(heading)).all(), out


@pytest.mark.xfail(strict=True, reason="a kick landing just past a one-pixel wall's centre line, between two of its "
                   "pixel centres, has passed none of the centres it overlaps, so crossed_pixel_centre lets it be "
                   "projected, and the projection pushes it out on the far side (benchmarks/soak.py counts such "
                   "motors beyond the random map's one-pixel wall at lambda 2)")
@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_a_kick_just_past_a_one_pixel_walls_centre_line_never_ends_beyond_it(backend):
    """Motors 2.6a from a one-pixel wall across the map (x = 20; beyond the force cut-off), at y =
    17.0-18.0 (between and on pixel centres), kicked 2.62a towards it in one substep: each
    candidate lands 0.02a past the wall's centre line (a 4.6-sigma kick at lambda 2; 3.6 sigma from
    contact). None may end beyond the wall."""
    from mmtorchrl.physics import wall_violations

    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[20, :] = 1
    with pytest.warns(UserWarning, match="split into 2 regions"):
        omap = prepare_map(grid, sensor_size=10)
    p = make_motor_params("full_control", lam=2.0, rotational_noise=False)
    ys = torch.linspace(17.0, 18.0, 11, dtype=torch.float64)
    n = ys.numel()
    pose = torch.stack([torch.full((n,), 17.4, dtype=torch.float64), ys, torch.zeros(n, dtype=torch.float64)], -1)
    noise = torch.zeros(n, p.n_substeps, 3, dtype=torch.float64)
    noise[:, 0, 0] = 2.62 / p.sigma_r
    zero = torch.zeros(n, dtype=torch.float64)
    out = channel_step(pose, zero, zero, p, omap, noise=noise, backend=backend)
    assert not wall_violations(omap, out, pose)["beyond_wall"].any(), out[:, :2]
    assert (out[:, 0] < 20).all(), out[:, :2]
