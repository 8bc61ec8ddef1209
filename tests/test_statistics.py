"""mjdob.statistics against independent computations.

- clopper_pearson_upper: equals scipy.stats.beta.ppf(1 - beta, k + 1, n - k) and solves the
  defining equation binom.cdf(k, n, eps) = beta (the largest P(fail) under which k or fewer
  failures still have probability beta); eps = 1 - beta^(1/n) for k = 0 in closed form.
- interval: the Clopper-Pearson ends solve their binomial tail equations; the Wilson
  interval from binomtest equals the closed-form wilson_interval.
- quantiles, cvar, ratio: by hand.
"""
import math

import numpy as np
import pytest
from scipy import stats

from mjdob import statistics as st


@pytest.mark.parametrize("k,n,beta", [(0, 10, 0.05), (3, 50, 0.05), (17, 300, 0.05),
                                      (1, 7, 0.2), (99, 100, 0.01)])
def test_one_sided_bound_is_the_beta_quantile_and_solves_the_tail_equation(k, n, beta):
    eps = st.clopper_pearson_upper(k, n, beta)
    assert eps == pytest.approx(stats.beta.ppf(1 - beta, k + 1, n - k), rel=1e-12)
    assert stats.binom.cdf(k, n, eps) == pytest.approx(beta, rel=1e-7)
    assert k / n < eps < 1


def test_one_sided_bound_closed_form_without_failures_and_edges():
    for n in (1, 5, 59, 300):
        assert st.clopper_pearson_upper(0, n, 0.05) == pytest.approx(1 - 0.05 ** (1 / n),
                                                                     rel=1e-12)
    assert st.clopper_pearson_upper(5, 5) == 1.0
    assert st.clopper_pearson_upper(0, 0) == 1.0
    with pytest.raises(ValueError):
        st.clopper_pearson_upper(6, 5)
    with pytest.raises(ValueError):
        st.clopper_pearson_upper(1, 5, 1.0)


def test_two_sided_exact_interval_solves_its_tail_equations():
    k, n, level = 4, 40, 0.95
    lo, hi = st.interval(k, n, "exact", level)
    assert stats.binom.sf(k - 1, n, lo) == pytest.approx((1 - level) / 2, rel=1e-6)
    assert stats.binom.cdf(k, n, hi) == pytest.approx((1 - level) / 2, rel=1e-6)
    assert st.interval(3, 0) == (0.0, 1.0)


def test_wilson_from_scipy_matches_the_closed_form():
    for k, n in ((0, 10), (3, 17), (12, 12)):
        a = st.interval(k, n, "wilson")
        b = st.wilson_interval(k, n)
        assert a == pytest.approx(b, abs=1e-12)


def test_quantiles_cvar_ratio_by_hand():
    v = [5.0, 1.0, math.nan, 3.0, "x", math.inf, 2.0, 4.0]
    assert st.quantiles(v, (0.0, 0.5, 1.0)) == [1.0, 3.0, 5.0]
    assert all(math.isnan(x) for x in st.quantiles([math.nan]))
    assert st.cvar([1.0, 9.0, 4.0, 7.0, 2.0], 0.6) == pytest.approx(8.0)   # worst 2 of 5
    assert st.cvar(np.arange(1.0, 101.0), 0.9) == pytest.approx(95.5)
    assert math.isnan(st.cvar([]))
    assert st.ratio(3.0, 4.0) == 0.75
    assert math.isnan(st.ratio(1.0, 0.0)) and math.isnan(st.ratio(math.inf, 2.0))
