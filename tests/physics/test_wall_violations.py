"""`wall_violations`: the independent check of the hard-core wall method (benchmarks/soak.py runs it,
tests/cli/test_soak.py tests the soak)."""
import numpy as np
import pytest
import torch

from mmtorchrl.physics import prepare_map, square_channel, wall_violations
from mmtorchrl.physics.maps import CONTACT
from mmtorchrl.physics.obstacles import CONTACT_TOL


def _wall_map(gap=()):
    """40x40 free map with a one-pixel wall across it at x = 20, open at the columns `gap`."""
    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[20, :] = 1
    grid[20, list(gap)] = 0
    return prepare_map(grid, sensor_size=10)


def _counts(found):
    return {k: v.nonzero().flatten().tolist() for k, v in found.items()}


@pytest.mark.filterwarnings("ignore:world. the map's free space is split")
def test_wall_violations_counts_each_kind():
    omap = _wall_map()
    lim = CONTACT - CONTACT_TOL  # what the hard-core method keeps from every pixel centre
    pose = torch.tensor([
        [20 - lim, 10.0, 0.0],  # 0: in contact, as close as the method allows
        [20 - lim + 2e-4, 10.0, 0.0],  # 1: 2e-4 closer: overlapping the wall
        [20.0, 30.0, 1.0],  # 2: centre inside an obstacle pixel
        [25.0, 20.0, 0.0],  # 3: on the far side of the wall (it started at x = 15)
        [12.0, 30.0, 0.0],  # 4: moved, but on its own side
        [-3.0, 10.0, 0.0],  # 5: outside the map
        [float("nan"), 10.0, 0.0],  # 6: NaN pose
        [10.0, 10.0, float("inf")],  # 7: inf orientation
        [10.0, 12.0, 0.0],  # 8: fine pose, NaN reward
    ], dtype=torch.float64)
    before = torch.tensor([[15.0, 20.0, 0.0]] * 9)
    reward = torch.zeros(9, 1)
    reward[8] = float("nan")
    found = wall_violations(omap, pose, before, [reward, torch.zeros(9, 1, 10, 10, dtype=torch.uint8)])
    assert _counts(found) == {"inside_obstacle": [1, 2], "beyond_wall": [3, 5], "non_finite": [6, 7, 8]}
    # without `before` only leaving the map is beyond a wall
    assert _counts(wall_violations(omap, pose))["beyond_wall"] == [5]


@pytest.mark.filterwarnings("ignore:world. the map's free space is split")
def test_wall_violations_a_gap_too_narrow_for_the_motor_is_a_wall():
    """Pixels 3 apart (two free pixels between) leave no room for a motor (it needs 2a from both
    centres): passing there is passing through the wall. Pixels 4 apart let it through exactly."""
    before = torch.tensor([[15.0, 19.5, 0.0]])
    through = torch.tensor([[25.0, 19.5, 0.0]])
    narrow = _wall_map(gap=(19, 20))
    assert wall_violations(narrow, through, before)["beyond_wall"].tolist() == [True]
    wide = _wall_map(gap=(19, 20, 21))  # obstacle pixels at y = 18 and 22
    middle = torch.tensor([[20.0, 20.0, 0.0]])
    for found in (wall_violations(wide, middle, before), wall_violations(wide, through, before)):
        assert not any(v.any() for v in found.values()), found


def test_wall_violations_overlap_matches_brute_force_distance_in_the_channel():
    """Independent of the 5x5 window: the distance to every obstacle pixel centre of the map and of
    the obstacle ring around it, at 20000 random points of the square channel and around it."""
    grid = square_channel()
    omap = prepare_map(grid, sensor_size=30)
    g = torch.Generator().manual_seed(0)
    H, W = grid.shape
    xy = torch.rand(20000, 2, generator=g, dtype=torch.float64) * torch.tensor([H + 6.0, W + 6.0]) - 3
    pose = torch.cat([xy, torch.zeros(20000, 1, dtype=torch.float64)], 1)
    found = wall_violations(omap, pose)
    ring = torch.nonzero(torch.from_numpy(np.pad(grid, 1, constant_values=1))).double() - 1
    near = torch.cdist(xy, ring).min(dim=1).values < CONTACT - CONTACT_TOL - 1e-4
    in_map = (xy[:, 0] >= -0.5) & (xy[:, 0] < H - 0.5) & (xy[:, 1] >= -0.5) & (xy[:, 1] < W - 0.5)
    assert torch.equal(found["beyond_wall"], ~in_map)
    assert torch.equal(found["inside_obstacle"], near & in_map)
    assert 1000 < int(found["inside_obstacle"].sum()) < 19000  # both kinds of point were drawn


def test_wall_violations_wraps_a_periodic_map():
    omap = prepare_map(square_channel(periodic=True), periodic=True, sensor_size=30)
    pose = torch.tensor([[14.0, 30.0, 0.0], [0.5, 30.0, 0.0]])  # free; inside the side wall
    for shift in (0.0, 32.0 * 3, -32.0 * 5):
        moved = pose + torch.tensor([0.0, shift, 0.0])
        assert _counts(wall_violations(omap, moved, pose)) == {"inside_obstacle": [1], "beyond_wall": [],
                                                                "non_finite": []}
