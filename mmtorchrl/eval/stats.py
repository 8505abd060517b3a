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


def arrival_summary(first_arrival, cap: float, **extra) -> dict:
    """summary() of first-arrival times (NaN = never arrived within `cap`): mean and CI of the runs
    that arrived, as before, plus what the runs that never arrived do to it:
    arrived: the fraction that arrived (Wilson CI); median: of the arrivals; median_all: over all
    runs with the never-arrived at +inf (None when half or more never arrived), the unbiased
    median; mean_capped: over all runs with the never-arrived counted at `cap`, a lower bound of
    the true mean (= mean when every run arrived). The arrivals' mean alone favours a policy that
    fails more often."""
    a = _np(first_arrival)
    ok = np.isfinite(a)
    n = int(a.size)
    median_all = lower_median(np.where(ok, a, np.inf)) if n else math.inf  # inf: half or more never arrived
    mean_capped = float(np.where(ok, a, float(cap)).mean()) if n else None
    return summary(a, arrived=proportion(int(ok.sum()), n), median=lower_median(a[ok]) if ok.any() else None,
                   median_all=median_all if math.isfinite(median_all) else None,
                   mean_capped=mean_capped, cap=float(cap), **extra)


def lower_median(x) -> float:
    """The lower of the two middle values for an even count (torch.median's convention, which the
    documented medians were computed with), the middle one for an odd count."""
    a = np.sort(_np(x))
    return float(a[(a.size - 1) // 2])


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
