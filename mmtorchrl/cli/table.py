"""Tables of an evaluate.py run's results.json: `python -m mmtorchrl.cli.table`."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mmtorchrl.errors import ConfigError
from mmtorchrl.eval.tables import _print_tables


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mmtorchrl.cli.table", description="Markdown tables of evaluate.py results")
    ap.add_argument("paths", nargs="+", type=Path, help="evaluate run dirs or results.json files")
    ap.add_argument("--period", action="store_true",
                    help="also print the channels protocol's channel_period.csv (tau per column of a period)")
    a = ap.parse_args(argv)
    try:
        for p in a.paths:
            _print_tables(p, a.period)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
