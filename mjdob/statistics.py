"""The statistics of the suite, in one place: intervals of a failure probability, the
one-sided Clopper-Pearson certificate, quantiles, CVaR and ratios of plain numbers.

Used by the sweep report (:mod:`mjdob.sweep`), the requirements (:mod:`mjdob.requirements`),
the robustness summary (:mod:`mjdob.robust_doc`), margins and ``mjdob tune``
(:mod:`mjdob.tune`). numpy and scipy only; no module of the package.

- :func:`wilson_interval`: the Wilson score interval, closed form (the sweep report's).
- :func:`interval`: two-sided interval from ``scipy.stats.binomtest``: ``wilson`` or
  ``exact`` (Clopper-Pearson).
- :func:`clopper_pearson_upper`: the one-sided upper bound eps with P(fail) <= eps at
  confidence 1 - beta: the (1 - beta) quantile of Beta(k + 1, n - k) (1 when k = n).
- :func:`quantiles`, :func:`cvar`, :func:`ratio`.
"""
from __future__ import annotations

import math

import numpy as np

INTERVALS = ("wilson", "exact")
INTERVAL_WORDS = {"wilson": "Wilson", "exact": "Clopper-Pearson"}
#: z of the two-sided 95 % normal interval (scipy.stats.norm.ppf(0.975))
Z95 = 1.959963984540054


def wilson_interval(failures: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a failure probability (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = failures / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def interval(failures: int, n: int, method: str = "wilson",
             level: float = 0.95) -> tuple[float, float]:
    """Two-sided confidence interval of a failure probability from
    ``scipy.stats.binomtest``: ``wilson`` (score) or ``exact`` (Clopper-Pearson). (0, 1)
    for no runs. ``method`` is checked by the caller (:func:`mjdob.requirements.interval`)."""
    if n == 0:
        return (0.0, 1.0)
    from scipy.stats import binomtest
    ci = binomtest(int(failures), int(n)).proportion_ci(confidence_level=level, method=method)
    return (float(ci.low), float(ci.high))


def clopper_pearson_upper(failures: int, n: int, beta: float = 0.05) -> float:
    """The one-sided Clopper-Pearson bound: with k = ``failures`` of n independent runs,
    P(fail) <= eps with confidence 1 - beta, eps the (1 - beta) quantile of
    Beta(k + 1, n - k); 1 when k = n (no run held) or n = 0."""
    k, n = int(failures), int(n)
    if not 0 <= k <= n:
        raise ValueError(f"failures must be in 0 .. n, got {k} of {n}")
    if not 0.0 < beta < 1.0:
        raise ValueError(f"beta must be in (0, 1), got {beta}")
    if k == n:
        return 1.0
    from scipy.stats import beta as beta_dist
    return float(beta_dist.ppf(1.0 - beta, k + 1, n - k))


def finite(values) -> np.ndarray:
    """The finite numbers of ``values`` (others and non-numbers dropped), as floats."""
    return np.asarray([x for x in values if isinstance(x, (int, float)) and math.isfinite(x)],
                      float)


def quantiles(values, qs=(0.05, 0.5, 0.95)) -> list[float]:
    """numpy's (linear) quantiles of the finite numbers of ``values``; NaN without any."""
    v = finite(values)
    return [float(x) for x in np.quantile(v, qs)] if v.size else [math.nan] * len(qs)


def cvar(values, alpha: float = 0.9) -> float:
    """Mean of the worst (largest) ``1 - alpha`` share of ``values`` (at least one value):
    the conditional value at risk of a cost. NaN for no values; inf if a worst value is."""
    v = np.sort(np.asarray(values, dtype=float))
    if v.size == 0:
        return math.nan
    k = max(1, int(math.ceil((1.0 - alpha) * v.size - 1e-12)))
    return float(v[-k:].mean())


def ratio(num: float, den: float) -> float:
    """num / den of plain numbers: NaN when either is not finite or den is 0 (a ratio
    that does not exist is not a number, never a silent inf or 0)."""
    if not (math.isfinite(num) and math.isfinite(den)) or den == 0:
        return math.nan
    return num / den
