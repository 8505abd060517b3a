"""Summary statistics for the evaluation JSON: n, mean, std and a 95% confidence interval."""
from __future__ import annotations

import math

import numpy as np

# two-sided 95% Student t quantiles for df = 1..30; beyond that the normal 1.96 (error < 2%)
_T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
        2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048,
        2.045, 2.042]


def t95(df: int) -> float:
    return _T95[df - 1] if 1 <= df <= len(_T95) else 1.96


def _np(x):
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=float).reshape(-1)


def summary(x, **extra) -> dict:
    """{n, mean, std (sample, ddof=1), sem, ci95: [lo, hi] (Student t on the mean)} of the finite
    values of x; NaN entries (e.g. motors that never arrived) are left out and counted as `missing`."""
    a = _np(x)
    finite = a[np.isfinite(a)]
    n = int(finite.size)
    out = dict(n=n, missing=int(a.size - n))
    if n == 0:
        out.update(mean=None, std=None, sem=None, ci95=[None, None])
    else:
        mean = float(finite.mean())
        std = float(finite.std(ddof=1)) if n > 1 else 0.0
        sem = std / math.sqrt(n)
        h = t95(n - 1) * sem if n > 1 else float("nan")
        out.update(mean=mean, std=std, sem=sem,
                   ci95=[mean - h, mean + h] if n > 1 else [None, None])
    out.update(extra)
    return out


def proportion(successes: int, n: int, **extra) -> dict:
    """Fraction with a 95% Wilson score interval."""
    if n == 0:
        return dict(n=0, mean=None, std=None, ci95=[None, None], **extra)
    p = successes / n
    z = 1.96
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return dict(n=n, mean=p, std=math.sqrt(p * (1 - p)), ci95=[c - h, c + h], **extra)
