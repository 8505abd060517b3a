"""Motors driven at walls never end up inside an obstacle or beyond a wall, never NaN/inf."""
import math

import numpy as np
import pytest
import torch

from mmtorchrl.physics import channel_step, cross_channel, make_motor_params, prepare_map, square_channel
from mmtorchrl.physics.maps import CONTACT, CUTOFF
from mmtorchrl.physics.obstacles import CONTACT_TOL, SEG_CLEARANCE, SEG_MIN_MOVE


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


@pytest.mark.parametrize("make,lam", [  # the quick subset runs the first
    (square_channel, 1.0), *(pytest.param(square_channel, lam, marks=pytest.mark.slow) for lam in (0.18, 2.0)),
    *(pytest.param(cross_channel, lam, marks=pytest.mark.slow) for lam in (0.18, 1.0, 2.0)),
], ids=["1.0-square", "0.18-square", "2.0-square", "0.18-cross", "1.0-cross", "2.0-cross"])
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


@pytest.mark.slow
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
    n = 200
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
    substep by 2.2-9a: past the centre of the pixels it then overlaps (the hard-core projection
    would push it out on the far side), or clear of the wall on the far side (from 4.5a for a
    one-pixel line, a candidate that needs no projection). None may end beyond the wall."""
    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[20:20 + thick, 5:35] = 1
    omap = prepare_map(grid, sensor_size=10)
    p = make_motor_params("full_control", lam=2.0, rotational_noise=False)
    kicks = torch.linspace(2.2, 9.0, 35, dtype=torch.float64)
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
    """The tunnelling guards reject only candidates past a pixel centre and substeps longer than
    SEG_MIN_MOVE whose path comes near a pixel centre: a noise-free motor driven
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


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_a_kick_just_past_a_one_pixel_walls_centre_line_never_ends_beyond_it(backend):
    """Motors 2.6a from a one-pixel wall across the map (x = 20; beyond the force cut-off), at y =
    17.0-18.0 (between and on pixel centres), kicked 2.62a towards it in one substep: each
    candidate lands 0.02a past the wall's centre line (a 4.6-sigma kick at lambda 2; 3.6 sigma from
    contact); between two pixel centres it has passed none of the centres it overlaps, and the
    projection would push it out on the far side. None may end beyond the wall."""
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


def _soak_module():
    """benchmarks/soak.py (its `random_map`)."""
    import importlib.util
    import os

    spec = importlib.util.spec_from_file_location("soak", os.path.join(os.path.dirname(__file__), "..", "..", "benchmarks",
                                                                       "soak.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _kicked(omap, start, kick, backend):
    """One control step at lambda 2 of motors at `start` (M, 2) with no propulsion and no other
    noise than the first substep's translation `kick` (M, 2); float64 poses (M, 3)."""
    p = make_motor_params("full_control", lam=2.0, rotational_noise=False)
    n = start.shape[0]
    pose = torch.cat([start, torch.zeros(n, 1, dtype=torch.float64)], 1)
    noise = torch.zeros(n, p.n_substeps, 3, dtype=torch.float64)
    noise[:, 0, :2] = kick / p.sigma_r
    zero = torch.zeros(n, dtype=torch.float64)
    return pose, channel_step(pose, zero, zero, p, omap, noise=noise, backend=backend)


def _beyond(omap, out, pose):
    from mmtorchrl.physics import wall_violations

    return wall_violations(omap, out, pose)["beyond_wall"]


def test_the_segment_check_constants_keep_the_free_space_parts():
    """The theory behind the segment check (obstacles.py, step 4). A move of SEG_MIN_MOVE between
    two positions that keep 2a - CONTACT_TOL from a pixel centre keeps SEG_CLEARANCE from it (the
    chord). No two pixel centres (integer points) are between 2 SEG_CLEARANCE and 2 (2a - CONTACT_TOL)
    apart: the distance to the pixel centres has no saddle in between, so the parts of the free space
    are the same at both distances. The sample points' 5x5 windows hold every pixel centre within
    SEG_CLEARANCE of the segment (points every 1a: each segment point within 0.5a of one)."""
    from mmtorchrl.physics.obstacles import _SEG_SPACING

    keep = CONTACT - CONTACT_TOL
    assert math.sqrt(keep ** 2 - (SEG_MIN_MOVE / 2) ** 2) >= SEG_CLEARANCE
    spacings = {math.hypot(i, j) for i in range(5) for j in range(5)}
    assert [g for g in spacings if 2 * SEG_CLEARANCE <= g < 2 * keep] == []
    assert SEG_CLEARANCE + _SEG_SPACING / 2 < CUTOFF  # the window holds every centre closer than 2.5a


def test_segment_blocked_matches_the_distance_to_every_pixel_centre():
    """Both implementations of the segment check against a brute-force distance from 1500 random
    segments (0-10a long) of the soak's random map to every obstacle pixel centre, the ring around it
    included."""
    from mmtorchrl.physics.obstacles import _nb_segment_blocked, segment_blocked

    grid = _soak_module().random_map(0)
    with pytest.warns(UserWarning, match="split into"):
        omap = prepare_map(grid, sensor_size=10)
    H, W = grid.shape
    g = torch.Generator().manual_seed(5)
    n = 1500
    a = torch.rand(n, 2, generator=g, dtype=torch.float64) * torch.tensor([H - 1.0, W - 1.0])
    step = torch.randn(n, 2, generator=g, dtype=torch.float64)
    b = a + step / step.norm(dim=1, keepdim=True) * torch.rand(n, 1, generator=g, dtype=torch.float64) * 10
    b = torch.minimum(torch.maximum(b, torch.zeros(2, dtype=torch.float64)), torch.tensor([H - 1.0, W - 1.0]))
    centres = torch.nonzero(torch.from_numpy(np.pad(grid, 1, constant_values=1))).double() - 1  # (K, 2)
    d = (b - a)[:, None]
    rel = a[:, None] - centres[None]  # start - centre
    u = (-(rel * d).sum(-1) / (d * d).sum(-1).clamp(min=1e-12)).clamp(0, 1)
    dist = (rel + u[..., None] * d).norm(dim=-1).min(dim=1).values
    sure = (dist - SEG_CLEARANCE).abs() > 1e-9
    want = dist < SEG_CLEARANCE
    noff, ncnt = omap.neighbor_table()
    got_nb = torch.tensor([_nb_segment_blocked(float(a[i, 0]), float(a[i, 1]), float(b[i, 0]), float(b[i, 1]), noff,
                                               ncnt, omap.pad, W, False) for i in range(n)])
    assert torch.equal(segment_blocked(omap, a, b)[sure], want[sure])
    assert torch.equal(got_nb[sure], want[sure])
    assert 0.2 * n < int(want.sum()) < 0.8 * n  # both kinds of segment were drawn


@pytest.mark.filterwarnings("ignore:world. the map's free space is split")
@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_a_kick_into_a_gap_narrower_than_the_motor_never_passes_it(backend):
    """A one-pixel wall across the map (x = 20) with a one-pixel gap (y = 15: the pixel centres
    beside it 2a apart), a two-pixel gap (y = 30-31: 3a apart) and a three-pixel gap (y = 45-47: 4a
    apart, where the motor just fits). Motors 1.75-3.4a in front of each gap's middle are kicked
    through it in one substep by 1.3-9a, straight and at up to 0.6 rad: none may pass the two narrow
    gaps, while every straight kick that ends clear of the wide gap's pixels does pass it, in full."""
    grid = np.zeros((40, 60), dtype=np.uint8)
    grid[20, :] = 1
    grid[20, [15, 30, 31, 45, 46, 47]] = 0
    omap = prepare_map(grid, sensor_size=10)
    gaps = torch.tensor([15.0, 30.5, 46.0], dtype=torch.float64)
    front = torch.tensor([1.75, 2.2, 2.8, 3.4], dtype=torch.float64)  # in front of the wall line
    angle = torch.linspace(-0.6, 0.6, 7, dtype=torch.float64)
    length = torch.linspace(1.3, 9.0, 15, dtype=torch.float64)
    G, F, A, L = torch.meshgrid(gaps, front, angle, length, indexing="ij")
    G, F, A, L = G.flatten(), F.flatten(), A.flatten(), L.flatten()
    start = torch.stack([20 - F, G], -1)
    kick = torch.stack([L * torch.cos(A), L * torch.sin(A)], -1)
    pose, out = _kicked(omap, start, kick, backend)
    _check_valid(omap, out)
    narrow = G < 40
    assert not _beyond(omap, out, pose).any(), out[_beyond(omap, out, pose)]
    assert (out[narrow, 0] < 20).all(), out[narrow & (out[:, 0] >= 20)]
    # straight through the wide gap, ending > 2.5a from its pixel centres (y = 44, 48): no force there
    through = ~narrow & (A.abs() < 1e-12) & (20 - F + L >= 22.2)
    assert int(through.sum()) > 20
    assert torch.allclose(out[through, :2], start[through] + kick[through], atol=1e-9, rtol=0)


@pytest.mark.filterwarnings("ignore:world. the map's free space is split")
@pytest.mark.parametrize("backend", [pytest.param("torch", marks=pytest.mark.slow), "numba"])  # torch: ~5 s each
@pytest.mark.parametrize("wall", ["one_pixel", "two_pixel", "diagonal"])
def test_oblique_kicks_never_end_beyond_a_wall(backend, wall):
    """Kicks of 1.3-9a in one substep at up to 1.5 rad either side of the wall's normal, from 2-3.6a off a
    one-pixel line, a two-pixel wall or a diagonal one-pixel line (pixel centres 1.41a apart along it,
    its free pixels touching corner to corner across it), at points between and on pixel centres:
    none may end beyond the wall; kicks along the wall 2.6a off its pixel centres (farther than
    SEG_CLEARANCE and the force cut-off) are taken in full."""
    grid = np.zeros((60, 60), dtype=np.uint8)
    if wall == "diagonal":
        grid[np.arange(60), np.arange(60)] = 1
        normal = torch.tensor([1.0, -1.0], dtype=torch.float64) / math.sqrt(2)  # towards the wall from x < y
        along = torch.tensor([1.0, 1.0], dtype=torch.float64) / math.sqrt(2)
        origin = torch.tensor([30.0, 30.0], dtype=torch.float64)  # a pixel centre of the wall
    else:
        grid[30:30 + (wall == "two_pixel") + 1, :] = 1
        normal = torch.tensor([1.0, 0.0], dtype=torch.float64)
        along = torch.tensor([0.0, 1.0], dtype=torch.float64)
        origin = torch.tensor([30.0, 30.0], dtype=torch.float64)
    omap = prepare_map(grid, sensor_size=10)
    shift = torch.tensor([0.0, 0.25, 0.5], dtype=torch.float64)  # in pixel-centre spacings along the wall
    off = torch.tensor([2.0, 2.4, 3.0, 3.6, 2.6], dtype=torch.float64)  # from the near pixel centres' line
    angle = torch.linspace(-1.5, 1.5, 13, dtype=torch.float64)
    length = torch.linspace(1.3, 9.0, 12, dtype=torch.float64)
    S, O, A, L = (t.flatten() for t in torch.meshgrid(shift, off, angle, length, indexing="ij"))
    spacing = math.sqrt(2) if wall == "diagonal" else 1.0  # between pixel centres along the wall
    start = origin + (S * spacing)[:, None] * along - O[:, None] * normal
    direction = torch.cos(A)[:, None] * normal + torch.sin(A)[:, None] * along
    kick = L[:, None] * direction
    pose, out = _kicked(omap, start, kick, backend)
    _check_valid(omap, out)
    side = lambda xy: ((xy - origin) @ normal) < 0  # noqa: E731  on the start's side of the wall's near line
    assert side(out[:, :2]).all(), out[~side(out[:, :2])]
    assert not _beyond(omap, out, pose).any()
    # the same motors kicked exactly along the wall, 2.6a off it
    parallel = O == 2.6
    pose, out = _kicked(omap, start[parallel], L[parallel, None] * along, backend)
    assert torch.allclose(out[:, :2], pose[:, :2] + L[parallel, None] * along, atol=1e-9, rtol=0)


@pytest.mark.filterwarnings("ignore:world. the map's free space is split")
def test_random_long_kicks_on_the_soak_map_pass_no_wall_and_both_backends_agree():
    """200 motors at random free points of the soak's random map (discs, rectangles, a one-pixel
    wall with one- and two-pixel gaps), each kicked in one substep in a random direction by 0-9a,
    then Eq. 7 and contact for the rest of the control step: no motor ends beyond a wall or inside an
    obstacle, the numba and torch backends agree, and most long kicks are taken."""
    from mmtorchrl.physics import wall_violations

    grid = _soak_module().random_map(0)
    omap = prepare_map(grid, sensor_size=10)
    g = torch.Generator().manual_seed(6)
    n = 200
    pts = omap.free_points().double()
    start = pts[torch.randint(len(pts), (n,), generator=g)]
    direction = torch.randn(n, 2, generator=g, dtype=torch.float64)
    kick = direction / direction.norm(dim=1, keepdim=True) * torch.rand(n, 1, generator=g, dtype=torch.float64) * 9
    pose, a = _kicked(omap, start, kick, "numba")
    _, b = _kicked(omap, start, kick, "torch")
    assert torch.allclose(a, b, atol=1e-9, rtol=0), (a - b).abs().max()
    found = wall_violations(omap, a, pose)
    assert not any(v.any() for v in found.values()), {k: int(v.sum()) for k, v in found.items()}
    moved = (a[:, :2] - start).norm(dim=1)
    assert int((moved > 4).sum()) > 0.6 * int((kick.norm(dim=1) > 4).sum())  # long kicks in the open are taken
    assert int(((kick.norm(dim=1) > SEG_MIN_MOVE) & (moved < 1e-9)).sum()) > 5  # those through walls are not
