"""Markdown tables of the figures in evaluate.py's results.json files.

    python -m mmtorchrl.eval.table outputs/evaluate/<run>            # every experiment of a run
    python -m mmtorchrl.eval.table outputs/evaluate/<run>/free_space/results.json

One row per figure and policy: n (and how many runs never arrived), mean [95% CI] and, where the
figure has them, its extras (lambda of Fig. 4c, early / on-time / arrived fractions of Fig. 6d).
docs/RESULTS.md is built from this output.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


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
                n = f"{s['n']}" + (f" ({s['missing']} never)" if s.get("missing") else "")
                unit = s.get("unit", "")
                out.append([fig, label, n, f"{_interval(s)} {unit}".strip(), ", ".join(extras)])
    return out


def result_files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    files = sorted(path.glob("*/results.json")) or sorted(path.glob("results.json"))
    if not files:
        raise SystemExit(f"table: no results.json under {str(path)!r}")
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Markdown tables of evaluate.py results")
    ap.add_argument("paths", nargs="+", type=Path, help="evaluate run dirs or results.json files")
    a = ap.parse_args(argv)
    for p in a.paths:
        for f in result_files(p):
            res = json.loads(f.read_text())
            print(f"\n`{f}` (experiment {res.get('experiment')}, seed {res.get('seed')})\n")
            print("| figure | policy | n | mean [95% CI] | |")
            print("|---|---|---|---|---|")
            for r in rows(res):
                print("| " + " | ".join(r) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
