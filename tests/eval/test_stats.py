"""Student t quantiles of the evaluation CIs against published values and the exact t distribution."""
import math

import numpy as np
import pytest

from mmtorchrl.eval.stats import _t_coverage, proportion, summary, t95

# two-sided 95% Student t quantiles (standard tables; R's qt(0.975, df))
KNOWN = {1: 12.7062, 2: 4.3027, 5: 2.5706, 10: 2.2281, 30: 2.0423, 31: 2.0395, 60: 2.0003, 99: 1.9842,
         100: 1.9840, 999: 1.9623, 10 ** 6: 1.9600}


@pytest.mark.parametrize("df", sorted(KNOWN))
def test_t95_matches_the_tables(df):
    assert t95(df) == pytest.approx(KNOWN[df], abs=1e-4)


def test_t95_covers_95_percent_of_the_exact_t_distribution():
    """The series branch (df > 30) against the exact finite-sum coverage; the bisection branch against
    the closed forms at df = 1 (Cauchy: tan(0.475 pi)) and df = 2 (coverage t / sqrt(2 + t^2) = 0.95)."""
    for df in (31, 45, 99, 100, 500, 999, 4001):
        assert _t_coverage(t95(df), df) == pytest.approx(0.95, abs=1e-7), df
    assert t95(1) == pytest.approx(math.tan(0.475 * math.pi), abs=1e-9)
    assert t95(2) == pytest.approx(0.95 * math.sqrt(2 / (1 - 0.95 ** 2)), abs=1e-9)
    ts = [t95(df) for df in range(1, 200)]
    assert all(a > b for a, b in zip(ts, ts[1:])) and ts[-1] > 1.96


@pytest.mark.parametrize("df", [0, -1, 2.5, True])
def test_t95_refuses_what_is_not_a_degree_of_freedom(df):
    with pytest.raises(ValueError, match="df must be an integer >= 1"):
        t95(df)


@pytest.mark.parametrize("n", [3, 32, 100])
def test_summary_ci95_is_the_t_interval(n):
    x = np.random.default_rng(n).normal(size=n)
    s = summary(x)
    half = (s["ci95"][1] - s["ci95"][0]) / 2
    assert s["mean"] == pytest.approx(x.mean())
    assert half == pytest.approx(KNOWN.get(n - 1, t95(n - 1)) * x.std(ddof=1) / math.sqrt(n), rel=1e-4)
    assert half / s["sem"] == pytest.approx(t95(n - 1), rel=1e-12)


def test_wilson_interval_keeps_the_normal_z():
    p = proportion(50, 100)  # Wilson at p = 1/2: centre 1/2, half-width z sqrt(1/4n + z^2/4n^2) / (1 + z^2/n)
    z = 1.96
    assert p["ci95"][1] - 0.5 == pytest.approx(z * math.sqrt(0.25 / 100 + z * z / 4e4) / (1 + z * z / 100), abs=1e-12)


@pytest.mark.parametrize("n", [1, 5, 20, 37, 100])
def test_wilson_bounds_at_none_and_all_are_exactly_zero_and_one(n):
    """At p = 0 the lower bound is 0 (not -1e-17, printed "-0.0"), at p = 1 the upper bound 1; the other bound is
    the closed-form z^2 / (n + z^2)."""
    z2 = 1.96 ** 2
    lo, hi = proportion(0, n)["ci95"]
    assert lo == 0.0 and str(lo) == "0.0" and hi == pytest.approx(z2 / (n + z2), abs=1e-12)
    lo, hi = proportion(n, n)["ci95"]
    assert hi == 1.0 and lo == pytest.approx(n / (n + z2), abs=1e-12)
