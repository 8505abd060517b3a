"""The paper's channels pixel by pixel, built here from the paper's channel dimensions alone."""
import numpy as np
import pytest

from mmtorchrl.physics import cross_channel, square_channel

CROSS = [  # the paper's 10x10 concave shape, rows top to bottom
    "1100000011", "1110000111", "0111111110"] + ["0011111100"] * 4 + ["0111111110", "1110000111", "1100000011"]


def _walls(shape, periodic):
    m = np.zeros(shape, dtype=np.uint8)
    m[:2, :] = m[-2:, :] = 1  # side walls, 2 px
    if not periodic:
        m[:, :2] = m[:, -2:] = 1  # end walls, 2 px
    return m


def _square_spec(periodic):
    m = _walls((29, 32 if periodic else 109), periodic)
    top_bottom, middle = ([2], [18]) if periodic else ([2, 34, 66, 98], [18, 50, 82])
    for c in top_bottom:
        m[2:11, c:c + 9] = 1  # top lane rows 2-10
        m[18:27, c:c + 9] = 1  # bottom lane rows 18-26
    for c in middle:
        m[10:19, c:c + 9] = 1  # middle lane rows 10-18
    return m


def _cross_spec(periodic):
    m = _walls((32, 36 if periodic else 122), periodic)
    shape = np.array([[int(ch) for ch in row] for row in CROSS], dtype=np.uint8)
    top_bottom, middle = ([2], [20]) if periodic else ([2, 38, 74, 110], [20, 56, 92])
    for c in top_bottom:
        m[2:12, c:c + 10] |= shape  # top lane rows 2-11
        m[20:30, c:c + 10] |= shape  # bottom lane rows 20-29
    for c in middle:
        m[10:20, c:c + 10] |= shape  # middle lane rows 10-19
    return m


@pytest.mark.parametrize("periodic", [False, True], ids=["finite", "periodic"])
def test_square_channel_is_specs(periodic):
    np.testing.assert_array_equal(square_channel(periodic=periodic), _square_spec(periodic))


@pytest.mark.parametrize("periodic", [False, True], ids=["finite", "periodic"])
def test_cross_channel_is_specs(periodic):
    np.testing.assert_array_equal(cross_channel(periodic=periodic), _cross_spec(periodic))


def test_paper_start_and_targets_are_free():
    sq, cr = square_channel(), cross_channel()
    assert sq.shape == (29, 109) and cr.shape == (32, 122)
    for m, target in ((sq, (14, 105)), (cr, (14, 115))):
        for i, j in ((14, 5), target):
            assert m[i - 1:i + 2, j - 1:j + 2].sum() == 0  # the motor's own pixel and its neighbours
