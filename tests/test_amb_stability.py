"""The AMB loop's linear stability under a parameter error (mjdob.amb_stability): an R
error leaves a position term in x1''' (negative stiffness for R > nominal) that the BDO,
which looks only at the velocity equation, cannot absorb."""
import pytest

import mjdob
from mjdob import amb_stability as st


def test_nominal_poles_are_the_designs():
    ev = st.poles(mjdob.get_scenario("amb-paper"))
    # (s + 40)^3 of q1, s + 40 of q2, s^2 + 200 s + 6400 of the BDO: -40 (x5), -160
    assert ev[0].real == pytest.approx(-160, rel=1e-6)
    assert all(abs(e + 40) < 0.1 for e in ev[1:])


def test_the_r_interval_and_its_mechanism():
    sc = mjdob.get_scenario("amb-paper")
    lo, hi = st.stable_interval(sc, "R", limit=0.1)
    p = sc.params
    # upper edge: theta1 theta3 e x4^2 = q10 (the position term eats the loop's stiffness)
    x4 = st.equilibrium(mjdob.apply_overrides(sc, [f"mismatch.R={hi!r}"]))[3]
    assert hi == pytest.approx(64000.0 / (p.theta1 * p.theta3 * x4 ** 2), rel=1e-3)
    assert 0.004 < hi < 0.007 and -0.05 < lo < -0.04
    assert st.abscissa(sc, "R", 0.9 * hi) < 0 < st.abscissa(sc, "R", 1.1 * hi)
    assert st.abscissa(sc, "R", 0.9 * lo) < 0 < st.abscissa(sc, "R", 1.1 * lo)
    # the same without the estimate: the observer does not see the term
    nodob = st.stable_interval(mjdob.get_scenario("amb-paper-nodob"), "R", limit=0.1)
    assert nodob == pytest.approx((lo, hi), abs=1e-5)


def test_a_matched_error_keeps_the_loop_stable():
    assert st.stable_interval(mjdob.get_scenario("amb-paper"), "m", limit=0.5,
                              step=0.05) == (-0.5, 0.5)
