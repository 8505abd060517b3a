"""Oriented sensor crop and local-frame target."""
import math

import numpy as np
import pytest
import torch

from mmtorchrl.physics import local_target, prepare_map, sensor_crop, square_channel

W = 30


def _block_ahead(theta):
    grid = np.zeros((80, 80), dtype=np.uint8)
    cx, cy = 40, 40
    bx, by = cx + 8 * math.cos(theta), cy + 8 * math.sin(theta)
    grid[int(round(bx)) - 1:int(round(bx)) + 2, int(round(by)) - 1:int(round(by)) + 2] = 1
    return prepare_map(grid, sensor_size=W), torch.tensor([[float(cx), float(cy), theta]])


@pytest.mark.parametrize("backend", ["numba", "torch"])
@pytest.mark.parametrize("theta", [0.0, math.pi / 2, math.pi, -math.pi / 2])
def test_obstacle_ahead_appears_in_forward_rows(theta, backend):
    omap, pose = _block_ahead(theta)
    img = sensor_crop(omap, pose, W, backend=backend)[0, 0]
    assert img.dtype == torch.uint8 and img.shape == (W, W)
    rows, cols = torch.nonzero(img, as_tuple=True)
    assert len(rows) == 9  # the 3x3 block, nothing else
    assert (rows < W // 2).all()  # ahead = the first rows
    assert rows.float().mean() == pytest.approx((W - 1) / 2 - 8, abs=0.6)
    assert cols.float().mean() == pytest.approx((W - 1) / 2, abs=0.6)  # centred laterally


def test_obstacle_on_the_right_appears_in_right_columns():
    grid = np.zeros((80, 80), dtype=np.uint8)
    grid[40, 30] = 1  # motor at (40, 40) facing +x: -y is its right
    omap = prepare_map(grid, sensor_size=W)
    img = sensor_crop(omap, torch.tensor([[40.0, 40.0, 0.0]]), W)[0, 0]
    rows, cols = torch.nonzero(img, as_tuple=True)
    assert len(rows) == 1 and cols.item() > W // 2


@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_outside_the_map_reads_one(backend):
    omap = prepare_map(np.zeros((50, 50), dtype=np.uint8), sensor_size=W)
    # motor 3a from the x = -0.5 edge, facing out of the map (-x)
    img = sensor_crop(omap, torch.tensor([[2.5, 25.0, math.pi]]), W, backend=backend)[0, 0]
    assert (img[:10] == 1).all()  # forward rows beyond the edge
    assert (img[W // 2:] == 0).all()  # behind: inside the empty map


def test_numba_and_torch_crops_agree_on_a_batch():
    omap = prepare_map(square_channel(), sensor_size=W)
    g = torch.Generator().manual_seed(0)
    pts = omap.free_points()
    pose = torch.cat([pts[torch.randint(len(pts), (500,), generator=g)],
                      (torch.rand(500, 1, generator=g) * 2 - 1) * math.pi], 1)
    a = sensor_crop(omap, pose, W, backend="numba")
    b = sensor_crop(omap, pose, W, backend="torch")
    assert (a != b).float().mean() < 1e-3  # only float rounding ties may differ
    assert a.float().mean() > 0.2  # the channel really is in view


def test_local_target_frame_and_projection():
    pose = torch.tensor([[1.0, 1.0, math.pi / 2], [0.0, 0.0, 0.0]])
    goal = torch.tensor([[1.0, 6.0], [100.0, 0.0]])
    t = local_target(pose, goal)
    assert torch.allclose(t[0], torch.tensor([5.0, 0.0]), atol=1e-6)  # straight ahead
    assert torch.allclose(t[1], torch.tensor([30.0, 0.0]), atol=1e-5)  # projected onto 30a
    t2 = local_target(torch.tensor([[0.0, 0.0, 0.0]]), torch.tensor([[0.0, 3.0]]))
    assert torch.allclose(t2, torch.tensor([[0.0, 3.0]]), atol=1e-6)  # +y is the motor's left
