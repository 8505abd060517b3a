"""How fast a training run learned: its evaluations against frames and wall-clock, read from the
run's TensorBoard events.

    python -m mmtorchrl.cli.runlog outputs/experiment/square_full_control/<time>
    python -m mmtorchrl.cli.runlog <run dir> --first 0.95   # also: first evaluation reaching 95 %
    python -m mmtorchrl.cli.runlog outputs/multirun/<time>  # a sweep: one row per run, success per evaluation
    python -m mmtorchrl.cli.runlog <run dir> --plot         # (re)draw <run dir>/learning_curve.png
    python -m mmtorchrl.cli.runlog <run dir> --scalar train/bc_pretrain_loss   # any logged scalar by frames
    python -m mmtorchrl.cli.runlog outputs/multirun/<time> --plot  # + sweep_curves.png: every run's evaluations

Every training run draws learning_curve.png into its run dir when it ends (train.py; needs
train.logger.backend=tensorboard), from the same events, so a resumed run's figure covers all of it.

Wall-clock is measured from the run's first logged scalar (the end of its first collected batch),
so it leaves out start-up (imports, numba compilation: seconds) and counts everything after it:
collection, updates, evaluations, checkpoints. A resumed run's pause shows as a jump.
"""
from __future__ import annotations

import logging
import math
import re
from pathlib import Path

from mmtorchrl.errors import ConfigError


def _events(run_dir):
    """A run's TensorBoard events (an EventAccumulator, loaded), or a ConfigError without tb/."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tb = Path(run_dir) / "tb"
    if not tb.is_dir():
        raise ConfigError(f"run dir: no TensorBoard folder {tb}; runlog reads the TensorBoard events that "
                          f"train.logger.backend=tensorboard writes (another backend or none, or not a run dir)")
    ea = EventAccumulator(str(tb), size_guidance={"scalars": 0})
    log = logging.getLogger("tensorboard")  # its INFO "No path found after <file>" ends every run's output
    level = log.level
    log.setLevel(max(level, logging.WARNING))
    try:
        ea.Reload()
    finally:
        log.setLevel(level)
    return ea


def _run_folders(sweep_dir) -> list[Path]:
    """The run folders (with a tb/) of a multirun folder, sorted by name, or a ConfigError."""
    runs = sorted(d for d in Path(sweep_dir).iterdir() if (d / "tb").is_dir())
    if not runs:
        raise ConfigError(f"sweep dir: no run folders with a tb/ folder under {sweep_dir}")
    return runs


def save_figure(fig, path) -> Path:
    """Write a matplotlib figure as PNG and release it."""
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def eval_history(run_dir) -> list[dict]:
    """[{frames, seconds, success_rate, mean_arrival_time}] for every evaluation of a run (timed arrival:
    also window_rate)."""
    ea = _events(run_dir)
    tags = set(ea.Tags()["scalars"])
    if "eval/success_rate" not in tags:
        return []
    t0 = min(ea.Scalars(t)[0].wall_time for t in tags if ea.Scalars(t))
    arrival = {e.step: e.value for e in ea.Scalars("eval/mean_arrival_time")} if "eval/mean_arrival_time" in tags else {}
    window = {e.step: e.value for e in ea.Scalars("eval/window_rate")} if "eval/window_rate" in tags else None
    return [{"frames": int(e.step), "seconds": e.wall_time - t0, "success_rate": e.value,
             "mean_arrival_time": arrival.get(e.step, math.nan),
             **({} if window is None else {"window_rate": window.get(e.step, math.nan)})}
            for e in ea.Scalars("eval/success_rate")]


# panels of the learning curve: (title, [(tag, label)]) drawn when the run logged the tag
CURVE_PANELS = (
    ("success", [("train/episode_success", "training episodes (with exploration noise)"),
                 ("train/demo_episode_success", "demonstrator's episodes"),
                 ("eval/success_rate", "evaluation (deterministic, fixed set)"),
                 ("eval_target/success_rate", "evaluation, target actor")]),
    ("return", [("train/episode_return", "training episodes"), ("eval/return", "evaluation"),
                ("eval_target/return", "evaluation, target actor")]),
    ("mean arrival time / τ", [("eval/mean_arrival_time", "evaluation"),
                               ("eval_target/mean_arrival_time", "evaluation, target actor")]),
    ("within [T_c, T_c + train.eval.window]", [("eval/window_rate", "evaluation"),
                                               ("eval_target/window_rate", "evaluation, target actor")]),
    ("loss", [("train/critic_loss", "critic"), ("train/bc_loss", "behaviour cloning")]),
    ("curriculum distance / a", [("train/curriculum_distance", "max start-target distance")]),
)


def _scalars(run_dir) -> dict:
    """{tag: (steps, values)} of a run's TensorBoard scalars."""
    ea = _events(run_dir)
    return {t: ([e.step for e in ea.Scalars(t)], [e.value for e in ea.Scalars(t)]) for t in ea.Tags()["scalars"]}


def scalar_table(run_dir, tag: str) -> str:
    """Markdown table of one logged scalar against frames, or a ConfigError naming the logged tags."""
    sc = _scalars(run_dir)
    if tag not in sc:
        raise ConfigError(f"--scalar: {run_dir} logged no {tag!r}; logged: {', '.join(sorted(sc))}")
    return "\n".join([f"| frames | {tag} |", "|---|---|"] + [f"| {f} | {v:.6g} |" for f, v in zip(*sc[tag])])


def learning_curve(run_dir, path=None) -> Path:
    """Draw `learning_curve_figure` to `path` (default <run dir>/learning_curve.png)."""
    return save_figure(learning_curve_figure(run_dir), path or Path(run_dir) / "learning_curve.png")


def learning_curve_figure(run_dir):
    """A run's learning curve: CURVE_PANELS against frames, one panel each (those the run logged);
    training series are running means over up to 20 logged values, evaluations drawn as points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    sc = _scalars(run_dir)
    panels = [(title, [(t, lab) for t, lab in series if t in sc]) for title, series in CURVE_PANELS]
    panels = [p for p in panels if p[1]]
    if not panels:
        raise ConfigError(f"run dir: {run_dir} logged no training scalars yet")
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.2 * len(panels)), sharex=True, squeeze=False)
    for ax, (title, series) in zip(axes[:, 0], panels):
        for tag, label in series:
            x, y = np.asarray(sc[tag][0]), np.asarray(sc[tag][1], dtype=float)
            if tag.startswith(("eval/", "eval_target/")):
                ax.plot(x, y, "o-", ms=3, label=label)
            else:
                k = max(1, min(20, len(y) // 5))
                smooth = np.convolve(y, np.ones(k) / k, mode="valid")
                ax.plot(x[k - 1:], smooth, label=label)
        ax.set_ylabel(title)
        if title == "loss":
            ax.set_yscale("log")
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("frames (motor-steps)")
    fig.suptitle(Path(run_dir).name, fontsize=9)
    fig.tight_layout()
    return fig


def reaches(success_rate: float, level: float) -> bool:
    """success_rate >= level, allowing 1e-6: TensorBoard (and results saved before evaluations
    returned exact k / n) hold float32, in which 95 of 100 episodes is 0.949999988."""
    return success_rate >= level - 1e-6


def first_reaching(history: list[dict], success: float) -> dict | None:
    """The first evaluation with success_rate reaching success (`reaches`), or None."""
    return next((h for h in history if reaches(h["success_rate"], success)), None)


def _job_overrides(run: Path) -> list[str] | None:
    """The command-line overrides Hydra recorded for a sweep job (`.hydra/overrides.yaml`), or None."""
    import yaml

    f = run / ".hydra" / "overrides.yaml"
    if not f.is_file():
        return None
    return [str(o) for o in (yaml.safe_load(f.read_text()) or [])]


def _seed_groups(runs: list[Path]) -> dict[str, list[str]]:
    """{label: run names} of runs that differ only in their seed. Sweep jobs are grouped by their
    recorded overrides without `env.seed=...` and labelled by the name (job number dropped, seed
    as `seed*`) and the swept overrides; folders without overrides by name (`...seed<k>`)."""
    over = {d.name: _job_overrides(d) for d in runs}
    values: dict[str, set] = {}
    for o in filter(None, over.values()):
        for item in o:
            k, _, v = item.partition("=")
            values.setdefault(k, set()).add(v)
    swept = {k for k, v in values.items() if len(v) > 1 and k not in ("env.seed", "+env.seed")}
    groups: dict[str, list[str]] = {}
    for name, o in over.items():
        m = re.fullmatch(r"(?:\d+_)?(.*seed)\d+", name)
        if o is None and m is None:
            continue
        base = (m.group(1) if m else name) + "*"
        if o is not None:
            tags = sorted(item for item in o if item.partition("=")[0] in swept)
            base += f" [{' '.join(tags)}]" if tags else ""
        groups.setdefault(base, []).append(name)
    return groups


def sweep_table(sweep_dir) -> str:
    """Markdown table of a multirun: one row per run folder (sorted by name) with its evaluation
    success at every evaluated frame count, then, for runs that differ only in their seed, the mean
    over those seeds ("<name>seed* [swept overrides]", with the number of seeds)."""
    runs = _run_folders(sweep_dir)
    hists = {d.name: {h["frames"]: h["success_rate"] for h in eval_history(d)} for d in runs}
    frames = sorted({f for h in hists.values() for f in h})
    cell = lambda v: "–" if v is None else f"{v:.2f}"  # noqa: E731
    lines = ["| run | " + " | ".join(f"{f}" for f in frames) + " |", "|---" * (len(frames) + 1) + "|"]
    lines += [f"| {name} | " + " | ".join(cell(h.get(f)) for f in frames) + " |" for name, h in hists.items()]
    for label, names in _seed_groups(runs).items():
        if len(names) > 1:
            hs = [hists[n] for n in names]
            vals = [[h[f] for h in hs if f in h] for f in frames]
            lines.append(f"| {label} (mean of {len(hs)}) | " +
                         " | ".join(cell(sum(v) / len(v) if len(v) == len(hs) else None) for v in vals) + " |")
    return "\n".join(lines)


def sweep_curves(sweep_dir, path=None) -> Path:
    """Evaluation success against frames of every run of a multirun in one figure (default
    <sweep dir>/sweep_curves.png), one line per run folder, labelled by its name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = _run_folders(sweep_dir)
    fig, ax = plt.subplots(figsize=(7, 4))
    for d in runs:
        h = eval_history(d)
        if h:
            ax.plot([e["frames"] for e in h], [e["success_rate"] for e in h], "o-", ms=3, label=d.name)
    ax.set_xlabel("frames (motor-steps)")
    ax.set_ylabel("evaluation success")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    return save_figure(fig, path or Path(sweep_dir) / "sweep_curves.png")

