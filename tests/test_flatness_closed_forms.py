"""The flatness controllers of ``mjdob/controllers`` against closed forms written out here.

- the plan of eq. (19): ``p(s) e^{-K s}`` with the initial derivatives ``e_j`` has
  ``p(s) = [sum_j e_j s^j / j!] e^{K s}`` truncated to degree r, i.e.
  ``a_k = sum_{j<=k} e_j / j! * K^(k-j) / (k-j)!`` (the Cauchy product of two series),
  and its derivatives are ``e^{-K s} (D - K)^j p`` (the operator identity, applied with
  numpy's polynomial derivative), not the Leibniz sums the code uses;
- eq. (18) on chains of integrators ``y_i^(r_i) = u_i + w_i`` (a nominal model written
  here): ``u_i = r_i^(r_i) - sum_j q_ij (y_i^(j) - r_i^(j)) - w_hat_i``, the gains from
  the error poles by expanding ``prod (s - p)`` by hand;
- the event controller on the same chains: between events ``u_i = y_ir^(r_i) - w_hat_i``
  with ``y_ir`` the closed-form plan, an event exactly when the Euclidean deviation
  exceeds eps, the three estimate uses, the dwell guard;
- the singularity guard: the initial sign, the threshold, the failure text word for word;
- the refusals word for word; a stacked controller equal to its members alone.
"""
import math
from dataclasses import dataclass
from math import comb, factorial

import numpy as np
import numpy.polynomial.polynomial as P
import pytest

from mjdob.controllers.event import (EventFlatness, derivative_table, fit_plan, fit_plans,
                                     neg_powers, plan_derivatives, plan_values)
from mjdob.controllers.flatness import (FeedbackLinearization, GuardedFlatness, GuardFailure,
                                        gains_from_poles, use_mask, zero_estimate)
from mjdob.errors import ConfigError, PlantFailure
from mjdob.signals import Estimate, NominalModel, Signals


# ---------------------------------------------------------------- closed forms of the plan

def plan_coeffs(e, K):
    """a_k = sum_{j<=k} e_j / j! K^(k-j) / (k-j)!  (p = e^{K s} sum e_j s^j / j!)."""
    r = len(e) - 1
    return np.array([sum(e[j] / factorial(j) * K ** (k - j) / factorial(k - j)
                         for j in range(k + 1)) for k in range(r + 1)])


def plan_value_derivatives(a, K, s, order):
    """(p e^{-K s})^(j)(s) = e^{-K s} ((D - K)^j p)(s), j = 0..order."""
    out, q = [], np.array(a, float)
    for _ in range(order + 1):
        out.append(P.polyval(s, q) * math.exp(-K * s))
        dq = P.polyder(q) if len(q) > 1 else np.zeros(1)
        q = P.polysub(dq, K * q)
    return np.array(out)


@pytest.mark.parametrize("r", [0, 1, 2, 3, 4])
def test_fit_plan_is_the_series_product(r):
    rng = np.random.default_rng(r)
    e, K = rng.normal(size=r + 1), 0.5 + 2 * rng.random()
    a = fit_plan(e, K)
    np.testing.assert_allclose(a, plan_coeffs(e, K), rtol=1e-12, atol=1e-12)
    # and the plan starts at e: (p e^{-Ks})^(j)(0) = e_j
    np.testing.assert_allclose(plan_value_derivatives(a, K, 0.0, r), e, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("r, order", [(2, 2), (3, 4), (1, 3)])
def test_plan_derivatives_are_the_operator_identity(r, order):
    rng = np.random.default_rng(10 + r)
    a, K = rng.normal(size=r + 1), 1.7
    for s in (0.0, 0.3, 1.25):
        np.testing.assert_allclose(plan_derivatives(a, K, s, order),
                                   plan_value_derivatives(a, K, s, order), rtol=1e-12, atol=1e-13)


def test_neg_powers_and_derivative_table():
    K = np.array([[0.5, 2.0, 3.0], [1.0, 1.5, 4.0]])
    pw = neg_powers(K, 3)
    assert pw.shape == (2, 3, 4)
    assert pw.tolist() == [[[(-k) ** m for m in range(4)] for k in row] for row in K.tolist()]
    a = np.arange(1.0, 5.0) * np.array([[1.0], [-2.0]])      # two cubics
    dc = derivative_table(a, 3)
    for i in range(4):
        for b in range(2):
            want = P.polyder(a[b], i) if i else a[b]
            np.testing.assert_array_equal([c[b] for c in dc[i]], want)


def test_fit_plans_and_plan_values_for_every_output_and_member():
    """(B, n_out, r + 1) at once, outputs of different K, members at different times."""
    rng = np.random.default_rng(3)
    B, n, r = 2, 3, 2
    K = np.array([[0.5, 2.0, 3.0], [1.0, 1.5, 4.0]])
    E = rng.normal(size=(B, n, r + 1))
    a = fit_plans(E, neg_powers(K, r))
    s = np.array([0.2, 0.9])
    order = 3
    got = plan_values(derivative_table(a, order), K, neg_powers(K, order), s, order)
    assert got.shape == (B, n, order + 1)
    for b in range(B):
        for i in range(n):
            np.testing.assert_allclose(a[b, i], plan_coeffs(E[b, i], K[b, i]), rtol=1e-12)
            np.testing.assert_allclose(got[b, i], plan_value_derivatives(a[b, i], K[b, i], s[b],
                                                                         order),
                                       rtol=1e-12, atol=1e-12)
    # one shared time for every member
    one = plan_values(derivative_table(a, r), K, neg_powers(K, r), 0.0, r)
    np.testing.assert_allclose(one, E, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("poles, q", [
    ((-1.0, -2.0, -3.0), (6.0, 11.0, 6.0)),          # s^3 + 6 s^2 + 11 s + 6
    ((-2.0, -2.0), (4.0, 4.0)),                       # (s + 2)^2
    ((-1 + 2j, -1 - 2j), (5.0, 2.0)),                 # s^2 + 2 s + 5
    ((-40.0,), (40.0,)),
])
def test_gains_from_poles_expand_the_error_polynomial(poles, q):
    got = gains_from_poles("controller.poles", poles)
    assert got.dtype == float and got.tolist() == pytest.approx(q, rel=1e-14)


def test_gains_from_poles_refuse_unstable_poles_by_field():
    with pytest.raises(ConfigError, match=r"^controller\.poles: every pole must have a "
                                          r"negative real part"):
        gains_from_poles("controller.poles", (-1.0, 0.5))


# ---------------------------------------------------------------- chains of integrators

@dataclass(frozen=True)
class ChainParams:
    gain: float = 1.0        # unused: the parameters a stacked model carries


class Chains(NominalModel):
    """Two flat outputs, written out by hand:

    - y1 = x0 of relative degree 2, the disturbance entering below the top:
      x0' = x1 + w0, x1' = u0, so (y1, y1') = (x0, x1 + w0) and y1'' = u0 (w constant);
    - y2 = x2 of relative degree 1: x2' = u1 + w1.

    The estimate therefore enters the flat outputs, the state map, the input map and the
    rates: a controller that passes the wrong estimate (or none) to any of them is seen.
    """

    flat_orders = (2, 1)
    batchable = True
    state = Signals(("x0", "x1", "x2"), ("m", "m/s", "m"))
    inputs = Signals(("u0", "u1"), ("m/s^2", "m/s"))
    disturbance = Signals(("w0", "w1"), ("m/s", "m/s"))

    def __init__(self, p=ChainParams()):
        self.p = p

    def dynamics(self, x, u, w):
        raise NotImplementedError

    def flat_outputs(self, x, est):
        x = np.asarray(x)
        return [np.stack([x[..., 0], x[..., 1] + est.w[..., 0]], axis=-1), x[..., 2:3]]

    def flat_state(self, ys, est):
        return np.stack([ys[0][..., 0], ys[0][..., 1] - est.w[..., 0], ys[1][..., 0]], axis=-1)

    def flat_input(self, x, v, est):
        return np.stack([v[..., 0], v[..., 1] - est.w[..., 1]], axis=-1)

    def flat_rates(self, x, u, est):
        return np.stack([u[..., 0], u[..., 1] + est.w[..., 1]], axis=-1)


def state_from(y, est):
    """Measured (x0, x2); x1 from the observer's state estimate (as HVAC's x2)."""
    y = np.asarray(y, float)
    return np.stack([y[..., 0], est.x[..., 0], y[..., 1]], axis=-1)


@dataclass(frozen=True)
class PolyRef:
    """r_i(t) = polynomial ``coeffs[i]`` (lowest power first)."""
    coeffs: tuple

    def derivatives(self, t, order):
        out = np.zeros((order + 1, len(self.coeffs)))
        for i, c in enumerate(self.coeffs):
            for j in range(order + 1):
                out[j, i] = P.polyval(t, P.polyder(c, j)) if j < len(c) else 0.0
        return out

    def __call__(self, t):
        return self.derivatives(t, 0)[0]


REF = PolyRef(((0.5, -0.2, 0.3, 0.1), (1.0, 0.4, -0.3)))
W = np.array([0.3, -0.7])
X1 = 0.25          # the observer's estimate of x1


def est(w=W, x1=X1):
    return Estimate(np.asarray(w, float), x=np.array([x1]))


def fl_closed_form(t, x, gains, w):
    """Eq. (18) on the chains: y1'' = u0 = r1'' - q10 (x0 - r1) - q11 (x1 + w0 - r1'),
    y2' = u1 + w1 = r2' - q20 (x2 - r2)."""
    R = REF.derivatives(t, 2)
    (q10, q11), (q20,) = gains
    return np.array([R[2, 0] - q10 * (x[0] - R[0, 0]) - q11 * (x[1] + w[0] - R[1, 0]),
                     R[1, 1] - q20 * (x[2] - R[0, 1]) - w[1]])


def test_feedback_linearization_is_eq18_with_and_without_the_estimate():
    gains = [gains_from_poles("q", (-1.0, -3.0)), gains_from_poles("q", (-5.0,))]
    y, t = np.array([0.9, 1.6]), 0.7
    x = np.array([0.9, X1, 1.6])
    for use, w_used in (("continuous", W), ("none", np.zeros(2))):
        ctrl = FeedbackLinearization(Chains(), REF, gains, use, state_from)
        ctrl.reset(0.0, y, est())
        np.testing.assert_allclose(ctrl.step(t, y, est()).u, fl_closed_form(t, x, gains, w_used),
                                   rtol=1e-13, atol=1e-13)


def test_feedback_linearization_takes_a_batch_of_measurements_row_by_row():
    """One controller, (B, p) measurements and a (B, ...) estimate: row b is eq. (18) of
    row b (the same bits as the row alone)."""
    gains = [gains_from_poles("q", (-1.0, -3.0)), gains_from_poles("q", (-5.0,))]
    ys = np.array([[0.9, 1.6], [-0.3, 0.2], [1.1, -0.8]])
    ws = np.array([[0.3, -0.7], [0.1, 0.2], [-0.4, 0.0]])
    x1 = np.array([0.25, -0.5, 0.75])
    ctrl = FeedbackLinearization(Chains(), REF, gains, "continuous", state_from)
    u = ctrl.step(0.7, ys, Estimate(ws, x=x1[:, None])).u
    assert u.shape == (3, 2)
    for b in range(3):
        x = np.array([ys[b, 0], x1[b], ys[b, 1]])
        np.testing.assert_allclose(u[b], fl_closed_form(0.7, x, gains, ws[b]), rtol=1e-13,
                                   atol=1e-13)
        assert u[b].tolist() == ctrl.step(0.7, ys[b], est(ws[b], x1[b])).u.tolist()


def test_feedback_linearization_refuses_events_word_for_word():
    with pytest.raises(ConfigError) as err:
        FeedbackLinearization(Chains(), REF, [(1.0, 2.0), (1.0,)], "events", lambda y, e: y)
    assert str(err.value) == ("controller.use_estimate: allowed for feedback linearization: "
                              "none, continuous; got 'events' (events is for the event-based "
                              "controller)")
    with pytest.raises(ConfigError) as err:
        FeedbackLinearization(Chains(), REF, [(1.0, 2.0), (1.0,)], "always", lambda y, e: y)
    assert str(err.value) == ("controller.use_estimate: allowed for feedback linearization: "
                              "none, continuous; got 'always'")


def test_zero_estimate_and_use_mask():
    e = Estimate(np.array([1.0, 2.0]), (np.array([3.0, 4.0]),), x=np.array([5.0]))
    z = zero_estimate(e)
    assert z.w.tolist() == [0.0, 0.0] and z.derivatives[0].tolist() == [0.0, 0.0]
    assert z.x is e.x
    assert use_mask("events", "events") is True and use_mask("none", "events") is False
    assert use_mask(np.array(["none", "events"]), "events").tolist() == [False, True]


# ---------------------------------------------------------------- the event controller

K2 = (2.0, 3.0)
Y0, X10 = np.array([0.9, 1.6]), 0.25


class Plan:
    """The closed-form plan of eqs. (19)-(20) on the chains, fitted at ``t_e`` from the
    state ``x``, the input applied before ``u_prev`` and the estimate in use ``w``."""

    def __init__(self, t_e, x, u_prev, w):
        R = REF.derivatives(t_e, 2)
        e = [[x[0] - R[0, 0], x[1] + w[0] - R[1, 0], u_prev[0] - R[2, 0]],
             [x[2] - R[0, 1], u_prev[1] + w[1] - R[1, 1]]]
        self.t_e, self.a = t_e, [plan_coeffs(ei, k) for ei, k in zip(e, K2)]

    def outputs(self, t, order):
        R = REF.derivatives(t, order)
        return [plan_value_derivatives(a, k, t - self.t_e, order) + R[:, i]
                for i, (a, k) in enumerate(zip(self.a, K2))]

    def position(self, t):
        return np.array([o[0] for o in self.outputs(t, 0)])

    def input(self, t, w):
        """u = (y_1r''(t), y_2r'(t) - w1)."""
        out = self.outputs(t, 2)
        return np.array([out[0][2], out[1][1] - w[1]])


def on_plan(plan, t, dy=(0.0, 0.0)):
    """A measurement (x0, x2) at the plan's positions (plus ``dy``)."""
    return plan.position(t) + np.asarray(dy)


def state(y, x1=X10):
    return np.array([y[0], x1, y[1]])


W0, W1, W2 = np.array([0.3, -0.7]), np.array([-0.2, 0.5]), np.array([0.6, 0.1])
USED = {"none": lambda latched, now: np.zeros(2), "continuous": lambda latched, now: now,
        "events": lambda latched, now: latched}


@pytest.mark.parametrize("use", ["none", "continuous", "events"])
def test_event_controller_is_the_closed_form_plan_and_replans_past_eps(use):
    eps = 0.05
    ctrl = EventFlatness(Chains(), REF, K2, eps, use, state_from=state_from)
    ctrl.reset(0.0, Y0, est(W0))
    assert ctrl.t_e == 0.0
    w_fit0 = W0 if use != "none" else np.zeros(2)
    plan = Plan(0.0, state(Y0), np.zeros(2), w_fit0)
    # on the plan (deviation 0): no event, feedforward of the reset plan
    t = 0.1
    out = ctrl.step(t, on_plan(plan, t), est(W1))
    assert out.event is False and ctrl.deviation == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(out.u, plan.input(t, USED[use](w_fit0, W1)), rtol=1e-11,
                               atol=1e-12)
    got = ctrl.planned(t, 3)
    assert [len(g) for g in got] == [4, 4]
    np.testing.assert_allclose(got[0], plan.outputs(t, 3)[0], rtol=1e-11, atol=1e-12)
    got = ctrl.planned(t)
    assert [len(g) for g in got] == [3, 2]
    np.testing.assert_allclose(got[1], plan.outputs(t, 1)[1], rtol=1e-11, atol=1e-12)
    # Euclidean deviation 0.99 eps (its 1-norm is 1.39 eps): still no event
    t = 0.2
    out = ctrl.step(t, on_plan(plan, t, (0.03 * 0.99, -0.04 * 0.99)), est(W1))
    assert out.event is False and ctrl.deviation == pytest.approx(0.99 * eps, rel=1e-9)
    assert ctrl.t_e == 0.0
    # what the loop records (Result.plan, Result.deviation): the plan the test compared
    # the measurement with, and the norm it compared with eps
    np.testing.assert_allclose(out.plan, [plan.outputs(t, 0)[i][0] for i in range(2)],
                               rtol=1e-12)
    assert out.deviation == ctrl.deviation
    u_prev = out.u
    # 1.01 eps (its max-norm is 0.81 eps): an event; the new plan starts at the measured
    # outputs and at the rates the last input gives with the estimate now in use
    t = 0.3
    y = on_plan(plan, t, (0.03 * 1.01, 0.04 * 1.01))
    out = ctrl.step(t, y, est(W2, 0.5))
    assert out.event is True and ctrl.deviation == pytest.approx(1.01 * eps, rel=1e-9)
    assert ctrl.t_e == t
    # at an event the recorded plan is the one in force before the replan
    np.testing.assert_allclose(out.plan, [plan.outputs(t, 0)[i][0] for i in range(2)],
                               rtol=1e-12)
    assert out.deviation == pytest.approx(1.01 * eps, rel=1e-9)
    latched = W2 if use == "events" else w_fit0
    w_sel = USED[use](latched, W2)
    plan = Plan(t, state(y, 0.5), u_prev, w_sel)
    np.testing.assert_allclose(out.u, plan.input(t, w_sel), rtol=1e-10, atol=1e-11)
    # between events: the new plan, with the estimate in use
    t = 0.45
    out = ctrl.step(t, on_plan(plan, t), est(W1))
    assert out.event is False
    np.testing.assert_allclose(out.u, plan.input(t, USED[use](latched, W1)), rtol=1e-10,
                               atol=1e-11)


def exact_controllers(eps):
    """Chains tracking constant references 1 from rest at 1: the plan is r itself, so a
    measurement 1 + dy deviates by exactly |dy| (dyadic numbers)."""
    from mjdob.references import Constant, Stack
    ref = Stack((Constant((1.0,)), Constant((1.0,))))
    return [EventFlatness(Chains(), ref, K2, eps, "none", state_from=state_from)
            for _ in range(2)]


def test_an_event_needs_a_deviation_strictly_above_eps():
    """|(0.375, 0.5)| = 0.625 exactly: equal to eps is no event, one ulp more is."""
    eps = 0.625
    one, other = exact_controllers(eps)
    zero = est(np.zeros(2), 0.0)
    one.reset(0.0, np.ones(2), zero)
    out = one.step(0.1, np.array([1.375, 1.5]), zero)
    assert one.deviation == eps and out.event is False
    batch = EventFlatness.stack([other, exact_controllers(np.nextafter(eps, 0))[0]])
    zeros = Estimate(np.zeros((2, 2)), x=np.zeros((2, 1)))
    batch.reset(0.0, np.ones((2, 2)), zeros)
    assert batch.t_e.tolist() == [0.0, 0.0]
    out = batch.step(0.1, np.array([[1.375, 1.5]] * 2), zeros)
    assert batch.deviation.tolist() == [eps, eps] and out.event.tolist() == [False, True]


def test_the_dwell_guard_holds_events_back_until_min_dwell_has_passed():
    eps, dwell = 0.05, 0.25
    ctrl = EventFlatness(Chains(), REF, K2, eps, "none", state_from=state_from,
                         min_dwell=dwell)
    zero = est(np.zeros(2))
    ctrl.reset(0.0, Y0, zero)
    plan = Plan(0.0, state(Y0), np.zeros(2), np.zeros(2))
    far = (0.1, 0.0)
    out = ctrl.step(0.125, on_plan(plan, 0.125, far), zero)
    assert out.event is False and ctrl.deviation > eps       # held back: 0.125 s < dwell
    y = on_plan(plan, 0.25, far)
    out = ctrl.step(0.25, y, zero)
    assert out.event is True and ctrl.t_e == 0.25             # t - t_e == dwell: allowed
    plan = Plan(0.25, state(y), out.u, np.zeros(2))
    out = ctrl.step(0.375, on_plan(plan, 0.375, far), zero)
    assert out.event is False and ctrl.deviation > eps       # 0.125 s since that event


def test_event_controller_refusals_word_for_word():
    def refused(message, *args, **kw):
        with pytest.raises(ConfigError) as err:
            EventFlatness(Chains(), REF, *args, **kw)
        assert str(err.value) == message

    refused("controller.use_estimate: allowed: none, continuous, events; got 'always'",
            K2, 0.05, "always")
    refused("controller.K: every K_i must be > 0 1/s, got [2.0, 0.0]", (2.0, 0.0), 0.05, "none")
    refused("controller.eps: must be > 0, got 0.0", K2, 0.0, "none")
    refused("controller.min_dwell: must be >= 0 s, got -0.1", K2, 0.05, "none", min_dwell=-0.1)
    EventFlatness(Chains(), REF, K2, 0.05, "none", min_dwell=0.0)   # the bound itself


# ---------------------------------------------------------------- the singularity guard

class Echo:
    """An inner controller that returns twice its measurement and records its calls."""

    def __init__(self):
        self.calls = []

    @classmethod
    def stack(cls, members):
        return cls()

    def reset(self, t, y, est):
        self.calls.append(("reset", t, np.asarray(y).tolist(), est))

    def step(self, t, y, est):
        from mjdob.signals import ControlOutput
        self.calls.append(("step", t, np.asarray(y).tolist(), est))
        return ControlOutput(np.asarray(y, float) * 2.0)


def guard(threshold=0.1):
    return GuardedFlatness(Echo(), index=1, threshold=threshold, label="x4", unit="Wb",
                           who="controller (25)")


def failure_text(v, t, th=0.1):
    return (f"controller (25): x4 = {v:.3g} Wb at t = {t:.6g} s has reached the singularity "
            f"x4 = 0 (|x4| < x4_min = {th} Wb or sign change since the start)")


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_guard_keeps_the_initial_sign_and_the_threshold(sign):
    g, e = guard(), est()
    g.reset(0.0, np.array([5.0, sign * 0.5]), e)
    assert g.inner.calls == [("reset", 0.0, [5.0, sign * 0.5], e)]
    y = np.array([1.0, sign * 0.1])                  # exactly at the threshold: allowed
    assert g.step(0.1, y, e).u.tolist() == [2.0, sign * 0.2]
    assert g.inner.calls[-1] == ("step", 0.1, [1.0, sign * 0.1], e)
    for v, t in ((sign * 0.0999, 0.2), (-sign * 0.5, 0.3), (-sign * 0.0, 0.4)):
        with pytest.raises(PlantFailure) as err:
            g.step(t, np.array([1.0, v]), e)
        assert str(err.value) == failure_text(v, t)
    assert len(g.inner.calls) == 2                   # the inner controller never ran


def test_a_zero_start_counts_as_positive_and_the_threshold_must_be_positive():
    g = guard()
    g.reset(0.0, np.array([0.0, 0.0]), est())
    assert g.step(0.1, np.array([0.0, 0.2]), est()).u.tolist() == [0.0, 0.4]
    with pytest.raises(ConfigError) as err:
        guard(0.0)
    assert str(err.value) == "controller.x4_min: must be > 0 Wb, got 0.0"


def test_the_guards_default_words():
    g = GuardedFlatness(Echo(), index=0, threshold=0.5)
    g.reset(0.0, np.array([1.0]), est())
    with pytest.raises(PlantFailure) as err:
        g.step(0.25, np.array([0.25]), est())
    assert str(err.value) == ("controller: y = 0.25  at t = 0.25 s has reached the singularity "
                              "y = 0 (|y| < y_min = 0.5  or sign change since the start)")
    with pytest.raises(ConfigError) as err:
        GuardedFlatness(Echo(), index=0, threshold=-1.0)
    assert str(err.value) == "controller.y_min: must be > 0 , got -1.0"


def test_the_guard_of_a_batch_names_each_failing_member_with_its_own_threshold():
    g = GuardedFlatness.stack([guard(0.1), guard(0.2), guard(0.3), guard(0.1)])
    e = est(np.zeros((4, 2)), np.zeros(4))
    g.reset(0.0, np.array([[0.0, 0.5], [0.0, -0.5], [0.0, 0.5], [0.0, 0.0]]), e)
    assert g.inner.calls[-1][:3] == ("reset", 0.0, [[0.0, 0.5], [0.0, -0.5], [0.0, 0.5],
                                                     [0.0, 0.0]])
    ok = np.array([[0.0, 0.1], [0.0, -0.2], [0.0, 0.3], [0.0, 0.1]])   # each at its threshold
    assert g.step(0.1, ok, e).u.tolist() == (2 * ok).tolist()
    assert g.inner.calls[-1][:2] == ("step", 0.1)
    bad = np.array([[0.0, 0.1], [0.0, -0.19], [0.0, 0.2999], [0.0, 0.1]])
    with pytest.raises(GuardFailure) as err:
        g.step(0.2, bad, e)
    assert err.value.members.tolist() == [1, 2]
    assert err.value.messages == [failure_text(-0.19, 0.2, 0.2), failure_text(0.2999, 0.2, 0.3)]
    assert str(err.value) == "; ".join(err.value.messages)
