"""Summary statistics for the evaluation JSON: n, mean, std and a 95% confidence interval."""
from __future__ import annotations

import math
from functools import lru_cache
from statistics import NormalDist

import numpy as np

_Z975 = NormalDist().inv_cdf(0.975)  # 1.959964: the normal quantile that t95 tends to


def _t_coverage(t: float, df: int) -> float:
    """P(|T| < t) for Student's t with integer df (Abramowitz & Stegun 26.7.3-4: a finite sum in
    cos(theta), theta = atan(t / sqrt(df)), exact up to rounding)."""
    theta = math.atan(t / math.sqrt(df))
    c2, s = math.cos(theta) ** 2, math.sin(theta)
    odd = df % 2
    term = math.cos(theta) if odd else 1.0
    total = 0.0
    for k in range(odd + 2, df + 1, 2):  # df - 1 (odd) or df / 2 (even) terms
        total += term
        term *= c2 * (k - 1) / k
    return (2 / math.pi) * (theta + s * total) if odd else s * total


@lru_cache(maxsize=None)
def t95(df: int) -> float:
    """The two-sided 95% Student t quantile for df >= 1 degrees of freedom, within 1e-7 of the exact
    one: for df <= 30 the root of the exact coverage by bisection; above, the Cornish-Fisher series
    in 1/df to fourth order (A&S 26.7.5), whose error is largest at df = 31 (3e-8)."""
    if not (isinstance(df, (int, np.integer)) and not isinstance(df, bool) and df >= 1):
        raise ValueError(f"t95: df must be an integer >= 1, got {df!r}")
    df = int(df)
    if df <= 30:
        lo, hi = _Z975, 13.0  # t95(1) = 12.706
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _t_coverage(mid, df) < 0.95 else (lo, mid)
        return 0.5 * (lo + hi)
    x = _Z975
    g1 = (x ** 3 + x) / 4
    g2 = (5 * x ** 5 + 16 * x ** 3 + 3 * x) / 96
    g3 = (3 * x ** 7 + 19 * x ** 5 + 17 * x ** 3 - 15 * x) / 384
    g4 = (79 * x ** 9 + 776 * x ** 7 + 1482 * x ** 5 - 1920 * x ** 3 - 945 * x) / 92160
    return x + g1 / df + g2 / df ** 2 + g3 / df ** 3 + g4 / df ** 4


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
    """The lower of the two middle values for an even count (torch.median's convention, that of
    every median in the docs), the middle one for an odd count."""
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
    # at p = 0 (1) the lower (upper) bound is exactly 0 (1); rounding would put it a few 1e-17 off (printed "-0.0")
    lo, hi = (0.0 if successes == 0 else c - h), (1.0 if successes == n else c + h)
    return dict(n=n, mean=p, std=math.sqrt(p * (1 - p)), ci95=[lo, hi], **extra)


def median_ci(x) -> list:
    """Distribution-free 95% interval of the median: [x_(k), x_(n-k+1)] of the sorted values with the
    largest k whose binomial coverage 1 - 2 P(Bin(n, 1/2) <= k - 1) is still >= 95%. Values may be
    +inf (runs that never arrived); [None, None] below n = 6, where no such k exists."""
    a = np.sort(_np(x))
    n = int(a.size)
    k, tail = 0, 0.0
    while True:
        nxt = tail + math.comb(n, k) / 2.0 ** n  # P(Bin <= k)
        if 2 * nxt > 0.05:
            break
        tail, k = nxt, k + 1
    if k == 0:
        return [None, None]
    lo, hi = float(a[k - 1]), float(a[n - k])
    return [lo, hi if math.isfinite(hi) else None]
