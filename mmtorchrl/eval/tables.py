"""Markdown tables of the figures in evaluate.py's results.json files.

    python -m mmtorchrl.cli.table outputs/evaluate/<run>            # every experiment of a run
    python -m mmtorchrl.cli.table outputs/evaluate/<run>/free_space/results.json
    python -m mmtorchrl.cli.table outputs/evaluate/<run> --period   # + channels: tau per column of a period

One row per figure and policy: n (and how many runs never arrived), mean [95% CI] and, where the
figure has them, its extras (lambda of Fig. 4c, early / on-time / arrived fractions of Fig. 6d; for
first arrivals with runs that never arrived, the mean over all runs with those counted at the cap,
a lower bound, and the median over all runs).
docs/RESULTS.md is built from this output.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

from mmtorchrl.errors import ConfigError


def _fmt(x, digits=3):
    return "–" if x is None else f"{x:.{digits}f}"


def _interval(s: dict, digits=3, scale=1.0) -> str:
    if s.get("mean") is None:
        return "–"
    lo, hi = s.get("ci95", [None, None])
    ci = f" [{_fmt(lo * scale, digits)}, {_fmt(hi * scale, digits)}]" if lo is not None else ""
    return f"{s['mean'] * scale:.{digits}f}{ci}"


def rows(results: dict) -> list[list[str]]:
    """[figure, policy, n, mean [CI], extras] for every summary in one results.json."""
    out = []
    for fig, per_policy in results.get("figures", {}).items():
        for label, val in per_policy.items():
            for s in (val if isinstance(val, list) else [val]):
                if not isinstance(s, dict) or "n" not in s:
                    continue
                extras = []
                if "lam" in s:
                    extras.append(f"λ={s['lam']}")
                for k in ("early", "on_time", "in_window", "arrived"):
                    if isinstance(s.get(k), dict):
                        extras.append(f"{k} {_interval(s[k], 1, 100.0)}%")
                if "median" in s and s["median"] is not None:
                    extras.append(f"median {s['median']:.2f}")
                vs = s.get("vs_planner")
                if isinstance(vs, dict) and vs.get("n"):  # generalisation: time relative to the full-map planner
                    extras.append(f"vs {s.get('planner', 'planner')}: {_interval(vs, 2)}x per pair, "
                                  f"ratio of means {vs['ratio_of_means']:.2f}x ({vs['n']} pairs)")
                if s.get("missing") and s.get("mean_capped") is not None:  # first arrivals with runs that never arrived
                    all_runs = "–" if s.get("median_all") is None else f"{s['median_all']:.2f}"
                    extras.append(f"all runs (never = {s['cap']:g}): mean ≥ {s['mean_capped']:.2f}, median {all_runs}")
                n = f"{s['n']}" + (f" ({s['missing']} never)" if s.get("missing") else "")
                unit = s.get("unit", "")
                out.append([fig, label, n, f"{_interval(s)} {unit}".strip(), ", ".join(extras)])
    return out


def result_files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    if not path.exists():
        raise ConfigError(f"table: {str(path)!r} does not exist; give an evaluate run dir or a results.json")
    files = sorted(path.glob("*/results.json")) or sorted(path.glob("results.json"))
    if not files:
        raise ConfigError(f"table: no results.json under {str(path)!r}")
    return files


def read_results(f: Path) -> dict:
    """A results.json written by evaluate.py, or a one-line ConfigError."""
    try:
        res = json.loads(f.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ConfigError(f"table: {str(f)!r} is not a results.json of evaluate.py ({type(e).__name__})") from None
    if not isinstance(res, dict) or not isinstance(res.get("figures", {}), dict):
        raise ConfigError(f"table: {str(f)!r} is not a results.json of evaluate.py (no figures mapping)")
    return res


def period_tables(csv_path: Path) -> str:
    """Markdown, one table per world of channel_period.csv (the channels protocol): a row per column of
    the period (y mod period), a column per policy, tau spent there per period travelled; last row the sum."""
    data = {}
    with open(csv_path, newline="") as f:
        for r in csv.DictReader(f):
            data.setdefault(r["world"], {}).setdefault(r["policy"], {})[int(r["column"])] = float(r["tau_per_period"])
    out = []
    for world, per_policy in data.items():
        labels = list(per_policy)
        cols = sorted(next(iter(per_policy.values())))
        out.append(f"\n{world}: tau per column (y mod period) per period travelled\n")
        out.append("| column | " + " | ".join(labels) + " |")
        out.append("|---|" + "---|" * len(labels))
        out += [f"| {c} | " + " | ".join(f"{per_policy[lb].get(c, float('nan')):.3f}" for lb in labels) + " |"
                for c in cols]
        out.append("| per period | " + " | ".join(f"{sum(per_policy[lb].values()):.3f}" for lb in labels) + " |")
    return "\n".join(out)


def _print_tables(p: Path, period: bool):
    """The tables of every results.json at `p` (a run dir or the file itself), markdown on stdout."""
    for f in result_files(p):
        res = read_results(f)
        print(f"\n`{f}` (experiment {res.get('experiment')}, seed {res.get('seed')})\n")
        print("| figure | policy | n | mean [95% CI] | |")
        print("|---|---|---|---|---|")
        for r in rows(res):
            print("| " + " | ".join(r) + " |")
        if period and (f.parent / "channel_period.csv").exists():
            print(period_tables(f.parent / "channel_period.csv"))
        elif period:
            print(f"\n(--period: no channel_period.csv beside {f}; the channels experiment writes it)")

