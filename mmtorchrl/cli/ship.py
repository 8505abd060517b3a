"""Ship a trained policy: copy the policy part of a checkpoint into mmtorchrl/pretrained/<name>.pt.

    python -m mmtorchrl.cli.ship outputs/<run>/checkpoints/best.pt free_full_control
    python -m mmtorchrl.cli.ship outputs/<run>/checkpoints/best.pt free_full_control --force   # replace it
    python -m mmtorchrl.cli.ship <run>/checkpoints/best.pt free_full_control --actor target --mirror
        # the Polyak-averaged target actor, made mirror-symmetric (see export_policy)

`--out PATH` writes the file there instead (a variant to evaluate before shipping it).
Without --actor / --mirror the run's own config decides (its `ship` node: conf/config.yaml, set
by the recipes in conf/experiment/), so the docs' train.py + ship commands rebuild a shipped file.

The name should be the experiment's (conf/experiment/<name>.yaml) so that the docs' train.py
command reproduces it; afterwards mmtorchrl.list_pretrained() lists it and
mmtorchrl.load_policy(name) loads it.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mmtorchrl.agents.checkpoint import ACTORS, export_policy, load_checkpoint
from mmtorchrl.errors import ConfigError
from mmtorchrl.names import PRETRAINED_DIR


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mmtorchrl.cli.ship", description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", help="checkpoint file or run dir")
    ap.add_argument("name", help="pretrained name (file mmtorchrl/pretrained/<name>.pt)")
    ap.add_argument("--force", action="store_true", help="replace an already shipped policy of that name")
    ap.add_argument("--actor", choices=ACTORS, default=None,
                    help="online: the actor the run evaluated; target: the loss's Polyak-averaged target actor; "
                         "best: the one that won best.pt's evaluation (train.eval.target_actor) "
                         "(default: the run config's ship.actor, else online)")
    ap.add_argument("--mirror", action=argparse.BooleanOptionalAction, default=None,
                    help="make the policy mirror-symmetric: each action the mean over the observation and its "
                         "mirror image (default: the run config's ship.mirror, else no)")
    ap.add_argument("--out", default=None, help="write to this path instead of mmtorchrl/pretrained/<name>.pt")
    a = ap.parse_args(argv)
    if not a.name.replace("_", "").isalnum():
        print(f"ship: name must be letters, digits and '_', got {a.name!r}", file=sys.stderr)
        return 2
    dest = Path(a.out) if a.out else PRETRAINED_DIR / f"{a.name}.pt"
    if dest.is_dir():
        print(f"ship: --out {dest} is a directory; give the file to write (e.g. {dest / (a.name + '.pt')})",
              file=sys.stderr)
        return 2
    if dest.exists() and not a.force:
        what = "" if a.out else " (a shipped policy)"
        print(f"ship: {dest} already exists{what}; pass --force to replace it", file=sys.stderr)
        return 2
    try:  # no --actor / --mirror: the run's ship node decides (export_policy reads it)
        dest = export_policy(a.checkpoint, dest, extra={"name": a.name}, actor=a.actor, mirror=a.mirror)
    except ConfigError as e:
        print(e, file=sys.stderr)
        return 2
    except (OSError, RuntimeError) as e:  # torch.save's own error for a path it cannot open is a RuntimeError
        print(f"ship: cannot write {dest} ({type(e).__name__}: {str(e).splitlines()[0][-120:]})", file=sys.stderr)
        return 2
    done = load_checkpoint(dest)["export"]
    print(f"{dest} ({dest.stat().st_size / 1e3:.0f} kB; {done['actor']} actor{', mirror-symmetric' if done['mirror'] else ''})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
