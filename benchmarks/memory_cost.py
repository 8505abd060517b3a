"""What memory (agent.memory=gru) costs per training step: ms per `Trainer.update()` and collection
frames/s of the maze recipe, feed-forward and recurrent, each measured in the same run and printed
as a ratio to the feed-forward trainer.

    python benchmarks/memory_cost.py [--threads 1] [--updates 20] [--repeats 3] [-- hydra overrides]

The recipe is the one of docs/TRAINING.md's memory experiment (`experiment=maps_full_control
imitation=none world.family=maze world.maps=16 world.height=45 world.width=60`). Each trainer first
trains --fill-frames frames (filling its buffer), then times blocks of --updates updates (the best
block is kept). An update learns on agent.batch_size steps in both cases: 256 transitions, or 16
windows of replay.seq_len 16 learning steps, each after replay.burn_in steps that only warm the GRU up.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile

from hydra import compose, initialize_config_dir

sys.path.insert(0, os.path.dirname(__file__))

from update_cost import ms_per_update  # noqa: E402

from mmtorchrl.agents.trainer import Trainer  # noqa: E402
from mmtorchrl.cli.common import checked, one_line_main  # noqa: E402

CONF = os.path.join(os.path.dirname(__file__), "..", "conf")
RECIPE = ["experiment=maps_full_control", "imitation=none", "world.family=maze", "world.maps=16", "world.height=45",
          "world.width=60", "train.eval.num_episodes=0", "train.logger.backend=none", "train.logger.progress=false"]
VARIANTS = [("feed-forward", ["agent.memory=none"]),
            ("gru, burn-in 16", ["agent.memory=gru"]),
            ("gru, burn-in 8", ["agent.memory=gru", "replay.burn_in=8"])]


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--threads", type=checked("int>=1"), default=1)
    ap.add_argument("--fill-frames", type=checked("int>=1"), default=3840,
                    help="frames trained first to fill the buffer")
    ap.add_argument("--updates", type=checked("int>=1"), default=20, help="updates per timed block")
    ap.add_argument("--repeats", type=checked("int>=1"), default=3, help="timed blocks per variant (the best is kept)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides (after --)")
    a = ap.parse_args(argv)
    out = {}
    for name, extra in VARIANTS:
        with initialize_config_dir(config_dir=os.path.abspath(CONF), version_base=None):
            cfg = compose("config", overrides=RECIPE + extra + [f"collector.total_frames={a.fill_frames}",
                                                                f"train.threads={a.threads}"] + list(a.overrides))
        with tempfile.TemporaryDirectory() as run_dir:
            trainer = Trainer(cfg, run_dir=run_dir)
            trainer.run()
            fps = [h["time/frames_per_s"] for h in trainer.history[1:]] or [trainer.history[0]["time/frames_per_s"]]
            out[name] = (ms_per_update(trainer, a.updates, a.repeats), max(fps))
    print(f"maze recipe, {a.threads} thread(s), batch of {cfg.agent.batch_size} learning steps; best of {a.repeats} x "
          f"{a.updates} updates; collection: the best batch of the fill run")
    ref_ms, ref_fps = out["feed-forward"]
    print(f"{'variant':18s} {'ms/update':>10s} {'ratio':>6s} {'frames/s':>9s} {'ratio':>6s}")
    for name, (ms, fps) in out.items():
        print(f"{name:18s} {ms:10.1f} {ms / ref_ms:6.2f} {fps:9.0f} {fps / ref_fps:6.2f}")
    return out


if __name__ == "__main__":
    one_line_main(main)
