"""Convert a training checkpoint whose replay buffer was pickled as TorchRL objects (segment trees)
or whose random state holds numpy objects into mmtorchrl's current form (tensors and plain values
only), which loads without unpickling anything.

    python -m mmtorchrl.cli.convert outputs/<run>/checkpoints/last.pt --trust            # in place
    python -m mmtorchrl.cli.convert old.pt --out new.pt --trust

Reading the old file unpickles it, which can run code that the file carries: only convert files
that you or someone you trust wrote. Without --trust nothing is read.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from mmtorchrl.errors import ConfigError


def convert(src, dest=None) -> Path:
    """Rewrite checkpoint `src` (trusted: it is unpickled) to `dest` (default: in place, atomically)."""
    import numpy as np
    import torch

    from mmtorchrl.agents.checkpoint import (
        FORMAT,
        _resolve,
        load_checkpoint,
        save_checkpoint,
    )

    src = _resolve(src)
    try:
        ck = torch.load(src, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure: not a torch file
        raise ConfigError(f"convert: {str(src)!r} is empty, truncated or not a torch file ({type(e).__name__})") from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise ConfigError(f"convert: {str(src)!r} is not an mmtorchrl checkpoint (expected format {FORMAT})")
    rng = ck.get("rng") or {}
    if isinstance(rng.get("numpy"), tuple):
        kind, keys, pos, has_gauss, cached = rng["numpy"]
        rng["numpy"] = {"kind": str(kind), "keys": torch.from_numpy(np.asarray(keys).astype(np.int64)),
                        "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(cached)}
    for name in ("replay", "bc_replay"):
        sampler = (ck.get(name) or {}).get("_sampler")
        if isinstance(sampler, dict):
            for k in ("_sum_tree", "_min_tree"):
                tree = sampler.get(k)
                if tree is not None and not isinstance(tree, torch.Tensor):
                    sampler[k] = tree[torch.arange(tree.capacity)].clone()
    ck.pop("format")
    ck.pop("path", None)
    dest = Path(dest) if dest is not None else src
    save_checkpoint(dest, ck)
    load_checkpoint(dest)  # the converted file loads without unpickling objects
    return dest


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m mmtorchrl.cli.convert", description=__doc__.split("\n\n")[0],
                                 epilog="Only convert checkpoints from a trusted source: reading one unpickles it.")
    ap.add_argument("checkpoint", help="the old checkpoint file (or its run dir)")
    ap.add_argument("--out", default=None, help="where to write the converted file (default: in place)")
    ap.add_argument("--trust", action="store_true", help="confirm that the file comes from a trusted source")
    a = ap.parse_args(argv)
    if not a.trust:
        raise ConfigError(f"convert: reading {a.checkpoint!r} unpickles it, which runs any code it carries; add "
                          f"--trust if you or someone you trust wrote it")
    print(f"converted: {convert(a.checkpoint, a.out)}")


if __name__ == "__main__":
    from mmtorchrl.cli.common import one_line_main

    one_line_main(main)
