"""The hand-drawn chip-like maps of the generalisation benchmark (mmtorchrl/eval/maps/*.png), drawn in numpy.

Each is 60 x 90 px (1 px = 1a, nonzero = obstacle, the map-file convention), larger than the 30a
sensor in both directions, with its way in on the side y = 0 and its way out on the side y = 89:

- `serpentine`: five baffles across the chip, open at alternate ends: a 12a-wide corridor that
  (13a between baffles, 12a round their ends) snakes back and forth, so the straight line to the goal always runs into a wall;
- `zigzag`: a 10a-wide corridor whose centre line zig-zags between x = 12 and x = 47;
- `chip`: three chambers (one with a pillar) joined by 8a-wide channels, two dead-end side
  channels and a junction, like a microfluidic chip.

`python -m mmtorchrl.eval.chip_maps` writes the PNGs (tests/eval/test_generalisation.py checks the
committed files are these drawings).
"""
from __future__ import annotations

import os

import numpy as np

from mmtorchrl.eval.splits import MAPS_DIR

SHAPE = (60, 90)


def _walled() -> np.ndarray:
    """All obstacle: drawings carve their free space out of it."""
    return np.ones(SHAPE, dtype=np.uint8)


def serpentine() -> np.ndarray:
    m = np.zeros(SHAPE, dtype=np.uint8)
    m[:2], m[-2:] = 1, 1
    for k, y in enumerate(range(14, 90 - 10, 15)):  # baffles at y = 14, 29, 44, 59, 74, 2 px thick
        rows = slice(0, 60 - 14) if k % 2 == 0 else slice(14, 60)  # a 12a gap (inside the 2-px side walls), alternate ends
        m[rows, y:y + 2] = 1
    return m


def zigzag() -> np.ndarray:
    m = _walled()
    ii, jj = np.meshgrid(np.arange(SHAPE[0]), np.arange(SHAPE[1]), indexing="ij")
    corners = [(12.0, -5.0), (47.0, 20.0), (12.0, 45.0), (47.0, 70.0), (30.0, 95.0)]
    dist = np.full(SHAPE, np.inf)
    for (x0, y0), (x1, y1) in zip(corners[:-1], corners[1:]):  # distance to each segment of the centre line
        d = np.array([x1 - x0, y1 - y0])
        t = np.clip(((ii - x0) * d[0] + (jj - y0) * d[1]) / (d @ d), 0, 1)
        dist = np.minimum(dist, np.hypot(ii - x0 - t * d[0], jj - y0 - t * d[1]))
    m[dist <= 5.0] = 0  # 10a across the centre line
    return m


def chip() -> np.ndarray:
    m = _walled()
    m[6:26, 8:30] = 0  # chamber 1 (with a pillar)
    m[14:19, 17:22] = 1
    m[34:56, 36:56] = 0  # chamber 2
    m[8:30, 64:84] = 0  # chamber 3
    m[12:20, 0:8] = 0  # inlet into chamber 1
    m[18:26, 30:40] = 0  # channel 1 -> junction
    m[18:46, 40:48] = 0  # junction, down into chamber 2
    m[2:18, 40:48] = 0  # dead end upwards from the junction
    m[38:46, 56:72] = 0  # channel 2 -> up into chamber 3
    m[30:46, 64:72] = 0
    m[44:52, 56:82] = 0  # dead end along the bottom of chamber 3
    m[16:24, 84:90] = 0  # outlet
    return m


MAPS = {"serpentine": serpentine, "zigzag": zigzag, "chip": chip}


def main(argv=None):
    import argparse
    import sys

    from PIL import Image

    p = argparse.ArgumentParser(prog="python -m mmtorchrl.eval.chip_maps",
                                description="Write the generalisation benchmark's chip maps as PNGs.")
    p.add_argument("--out", default=MAPS_DIR, help="folder to write <name>.png to (default: mmtorchrl/eval/maps)")
    out = p.parse_args(sys.argv[1:] if argv is None else argv).out
    os.makedirs(out, exist_ok=True)
    for name, draw in MAPS.items():
        path = os.path.join(out, f"{name}.png")
        Image.fromarray(draw() * 255).save(path)
        print(f"wrote {os.path.relpath(path)}")


if __name__ == "__main__":
    main()
