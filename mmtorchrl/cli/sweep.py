"""The table of a sweep's runs, from each run's summary.json (written by train.py at its end).

    python -m mmtorchrl.cli.sweep outputs/multirun/<time>

`SweepTable` is the Hydra callback (conf/config.yaml, hydra.callbacks) that prints it when a
`train.py -m ...` sweep ends."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from hydra.experimental.callback import Callback

from mmtorchrl.cli.common import one_line_main
from mmtorchrl.errors import ConfigError

COLUMNS = (("frames", "frames", "{:,}"), ("best_eval_success", "success", "{:.2f}"),
           ("transport", "transport v_max", "{:.3f}"), ("first_arrival", "first arrival tau", "{:.2f}"),
           ("channel_transport", "channel v_max", "{:.3f}"), ("timed_window", "in window", "{:.3f}"),
           ("wall_s", "min", "{:.1f}"))


def _value(rep: dict, key: str):
    if key == "wall_s":
        return None if rep.get("wall_s") is None else rep["wall_s"] / 60
    if key in rep.get("figures", {}):
        fig = rep["figures"][key]
        return fig.get("median") if key == "first_arrival" else fig.get("mean")
    return rep.get(key)


def _cell(rep: dict, key: str, fmt: str) -> str:
    """The value, and for a report figure its 95% interval ([lo, hi]; inf: runs that never arrived)."""
    v = _value(rep, key)
    if v is None:
        return "-"
    ci = rep.get("figures", {}).get(key, {}).get("ci95")
    if not ci or ci[0] is None:
        return fmt.format(v)
    return f"{fmt.format(v)} [{fmt.format(ci[0])}, {'inf' if ci[1] is None else fmt.format(ci[1])}]"


def table(sweep_dir) -> str:
    """A markdown table, one row per run of the sweep dir that wrote a summary.json (in job order)."""
    root = Path(sweep_dir)
    reports = []
    for f in root.glob("*/summary.json"):
        try:
            reports.append((f.parent.name, json.loads(f.read_text())))
        except (OSError, ValueError) as e:
            print(f"warning: {f}: not read ({type(e).__name__})", file=sys.stderr)
    if not reports:
        raise ConfigError(f"sweep: no <run>/summary.json under {str(root)!r}; a sweep dir is outputs/multirun/<time>")
    reports.sort(key=lambda r: (int(r[0].split("_")[0]) if r[0].split("_")[0].isdigit() else 1 << 30, r[0]))
    cols = [c for c in COLUMNS if any(_value(rep, c[0]) is not None for _, rep in reports)]
    rows = ["| run | " + " | ".join(c[1] for c in cols) + " |", "|---|" + "---|" * len(cols)]
    for name, rep in reports:
        cells = [_cell(rep, k, f) for k, _, f in cols]
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


class SweepTable(Callback):
    """Prints `table` of the sweep when a multirun ends."""

    def on_multirun_end(self, config, **kwargs):
        try:
            print(f"\nsweep {config.hydra.sweep.dir}:\n" + table(config.hydra.sweep.dir))
        except ConfigError as e:
            print(f"sweep: no table ({e})", file=sys.stderr)


def main(argv=None):
    import argparse

    p = argparse.ArgumentParser(prog="python -m mmtorchrl.cli.sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("sweep_dir")
    print(table(p.parse_args(argv).sweep_dir))


if __name__ == "__main__":
    one_line_main(main)
