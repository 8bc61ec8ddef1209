"""Issue 20: designs that survive real actuators and unmatched errors.

Observer conditioning (the command within the nominal range and rate), the planned U-CAT
reference (its nominal input checked through eq. (28) by code of its own, not the
planner's flat map), replans (19)-(20) within the limits, the AMB flux-channel BDO against
the closed form of its error system (6), and the new scenarios against their no-estimate
twins. The boundary tests (tests/test_boundary.py) run over every registered scenario, the
new ones included.
"""
import math

import numpy as np
import pytest

import mjdob
from mjdob.controllers.conditioning import Conditioned
from mjdob.controllers.event import EventFlatness
from mjdob.errors import ConfigError
from mjdob.observers.bdo import BDO
from mjdob.plants.amb import AMBFluxModel, AMBModel, AMBParams, touchdown_summary
from mjdob.plants.ucat import UCATModel, UCATParams
from mjdob.references import Transfer, TransferParams
from mjdob.scenarios.ucat import FLYABLE, REFERENCE_FRACTION, UCAT_THRUST_LIMITS
from mjdob.signals import ControlOutput, Estimate
from mjdob.sim import build, kernel_for

LIMITS = np.array(UCAT_THRUST_LIMITS)


# ---- conditioning ------------------------------------------------------------------------
class _Wild:
    """A controller whose commands are random and far beyond any limit."""

    def __init__(self, rng):
        self.rng, self.u_prev = rng, None

    def reset(self, t, y, est):
        pass

    def step(self, t, y, est):
        return ControlOutput(self.rng.normal(scale=1e4, size=3))


def test_the_conditioned_command_never_leaves_the_nominal_range_and_rate(rng):
    du = np.array([2.0, 2.0, 0.5])
    ctrl = Conditioned(_Wild(rng), LIMITS, du)
    ctrl.reset(0.0, None, None)
    T, prev = 0.01, None
    for k in range(2000):
        u = ctrl.step(k * T, None, None).u
        assert np.all(np.abs(u) <= LIMITS)
        if prev is not None:
            assert np.all(np.abs(u - prev) <= du * T * (1 + 1e-12))
        prev = u
    # the inner controller's (20) continues from what was sent
    np.testing.assert_array_equal(ctrl.inner.u_prev, prev)


def test_a_command_within_the_limits_passes_unchanged():
    class Small(_Wild):
        def step(self, t, y, est):
            return ControlOutput(np.array([1.0, -2.0, 0.3]) * math.sin(t))
    ctrl = Conditioned(Small(None), LIMITS, (np.inf,) * 3)
    ctrl.reset(0.0, None, None)
    for t in np.linspace(0, 3, 50):
        np.testing.assert_array_equal(ctrl.step(t, None, None).u,
                                      np.array([1.0, -2.0, 0.3]) * math.sin(t))


# ---- the planned reference ---------------------------------------------------------------
def thrust_of(ref, p: UCATParams, ts):
    """Eq. (28) solved for the thrust along the reference, written here from the body-frame
    equations (not through UCATModel.flat_input): body velocities from the world ones,
    body accelerations from the world ones and the rotating frame, then the three rows."""
    out = []
    for t in ts:
        D = ref.derivatives(t, 2)
        psi, r, dr = D[0, 2], D[1, 2], D[2, 2]
        c, s = math.cos(psi), math.sin(psi)
        u = c * D[1, 0] + s * D[1, 1]
        v = -s * D[1, 0] + c * D[1, 1]
        # d/dt (R^T p') = R^T p'' - r J R^T p', J = [[0, -1], [1, 0]]
        du = c * D[2, 0] + s * D[2, 1] + r * v
        dv = -s * D[2, 0] + c * D[2, 1] - r * u
        m11, m22, m33 = p.m + p.a11, p.m + p.a22, p.Iz + p.a33
        out.append([m11 * du - m22 * v * r + p.Xuu * u * abs(u),
                    m22 * dv + m11 * u * r + p.Yvv * v * abs(v),
                    m33 * dr + (m22 - m11) * u * v + p.Nrr * r * abs(r)])
    return np.array(out)


def flyable():
    spec = dict(FLYABLE)
    spec.pop("type")
    return Transfer(TransferParams(**{k: tuple(v) if isinstance(v, list) else v
                                      for k, v in spec.items()}))


def test_the_planned_reference_stays_within_its_fraction_of_the_nominal_limits():
    ts = np.arange(0.0, 120.0, 0.01)
    u = thrust_of(flyable(), UCATParams(), ts)
    ratio = np.max(np.abs(u) / LIMITS, axis=0)
    assert np.all(ratio <= REFERENCE_FRACTION), ratio
    # ... and the check can fail: the paper's circle at 0.2 rad/s is far outside
    from mjdob.references import Circle, CircleParams
    paper = thrust_of(Circle(CircleParams()), UCATParams(), ts[ts >= 10.0])
    assert np.max(np.abs(paper) / LIMITS) > 1.0


def test_the_planned_reference_is_continuous_to_second_order_and_joins_the_circle():
    ref, p = flyable(), flyable().p
    for t in (p.move_start + 1e-9, p.turn_duration, p.duration):
        a, b = ref.derivatives(t - 1e-7, 2), ref.derivatives(t + 1e-7, 2)
        np.testing.assert_allclose(a, b, atol=1e-5)
    for t in (p.duration, p.duration + 30.0):
        X, Y = ref(t)[:2]
        assert math.hypot(X - p.center[0], Y - p.center[1]) == pytest.approx(p.radius)
    # it starts at rest at the start
    np.testing.assert_allclose(ref.derivatives(0.0, 2), [list(p.start), [0, 0, 0], [0, 0, 0]],
                               atol=1e-12)


def test_bad_transfer_parameters_are_one_line_errors():
    sc = mjdob.get_scenario("ucat-real-thrust")
    with pytest.raises(ConfigError, match="reference.turn_duration"):
        mjdob.apply_overrides(sc, ["reference.turn_duration=50.0"])
    with pytest.raises(ConfigError, match="controller.u_max"):
        mjdob.apply_overrides(sc, ["controller.u_max=[1.0, 2.0]"])
    with pytest.raises(ConfigError, match="controller.u_max"):
        mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["controller.condition=true"])


# ---- replans within the limits -----------------------------------------------------------
def replan_input(u_limit):
    """The planned nominal input over 2 s after the first plan from far off the reference."""
    nominal = UCATModel(UCATParams())
    ctrl = EventFlatness(nominal, flyable(), [2.0] * 3, 0.05, "none", u_limit=u_limit)
    est = Estimate(w=np.zeros(3), derivatives=())
    y = np.array([-3.0, 0.0, 4.5, 0.0, 0.3, 0.0])   # 1 m and 0.3 rad off the start
    ctrl.reset(0.0, y, est)
    return np.array([ctrl._input(t, est, ctrl._dc, ctrl.t_e, ctrl.coeffs)
                     for t in np.linspace(0, 2.0, 201)])


def test_replans_keep_the_planned_nominal_input_within_the_limits():
    free = replan_input(None)
    assert np.max(np.abs(free) / LIMITS) > 1.0          # the paper's K asks for more
    held = replan_input(LIMITS)
    assert np.max(np.abs(held) / LIMITS) <= 1.0


# ---- AMB flux channel --------------------------------------------------------------------
def test_flux_bdo_gains_and_error_matrix_follow_eq_6_per_channel():
    p = AMBParams()
    bdo = BDO(AMBFluxModel(p), [-40.0, -160.0], 2)
    c1, c2 = 200.0, 6400.0
    want0 = np.zeros((3, 4))
    want0[0, 1], want0[1, 2], want0[2, 3] = p.m * c1, c1, c1
    np.testing.assert_allclose(bdo.L[0], want0, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(bdo.L[1], want0 * c2 / c1, rtol=1e-12, atol=1e-6)
    eig = np.sort(np.linalg.eigvals(bdo.error_matrix).real)
    np.testing.assert_allclose(eig, [-160] * 3 + [-40] * 3, rtol=1e-9)


def test_flux_bdo_error_follows_the_closed_form_of_eq_6():
    """A constant error E3 in the x3 equation from t = 0, trajectory from scipy (Radau,
    rtol 1e-12); the estimate's error against e(t) = E3 (p1 e^{p1 t} - p2 e^{p2 t}) /
    (p1 - p2), the step response of E0 / W = s^2 / (s^2 + c1 s + c2). Tolerance: the
    discrete step's error per unit of E3 is of order |p2| T (a first-order hold over a
    period T of a response with poles up to p2), times 3."""
    from scipy.integrate import solve_ivp
    p = AMBParams()
    model = AMBFluxModel(p)
    E3, T, t_end = 0.05, 1e-5, 0.08
    w = np.array([0.0, E3, 0.0])
    u = np.array([0.0, 0.0])
    x0 = np.zeros(4)   # x1 = x4 = 0 stay 0: x3 alone moves, a stable trajectory
    ts = np.arange(0.0, t_end + T / 2, T)
    sol = solve_ivp(lambda t, x: model.dynamics(x, u, w), (0, t_end), x0, method="Radau",
                    rtol=1e-12, atol=1e-15, t_eval=ts)
    bdo = BDO(model, [-40.0, -160.0], 2)
    bdo.reset(sol.y[:, 0], u)
    got = [0.0]
    for k in range(1, len(ts)):
        bdo.update(sol.y[:, k], u, T)
        got.append(bdo.estimate().w[1])
    p1, p2 = -40.0, -160.0
    closed = E3 * (p1 * np.exp(p1 * ts) - p2 * np.exp(p2 * ts)) / (p1 - p2)
    err = E3 - np.array(got)
    assert np.max(np.abs(err - closed)) <= 3 * abs(p2) * T * E3
    # the force and the other flux channel see nothing
    assert abs(bdo.estimate().w[0]) < 1e-6 and abs(bdo.estimate().w[2]) < 1e-9 * E3 / T


def test_flux_options_refuse_what_they_cannot_do():
    amb = mjdob.get_scenario("amb-paper")
    with pytest.raises(ConfigError, match="controller.flux_estimate"):
        build(mjdob.apply_overrides(amb, ["controller.flux_estimate=true"]))
    with pytest.raises(ConfigError, match="observer.lumped"):
        build(mjdob.apply_overrides(amb, ["observer.lumped=current"]))
    with pytest.raises(ConfigError, match="observer.lumped"):
        build(mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["observer.lumped=flux"]))
    with pytest.raises(ConfigError, match="observer.lumped"):
        mjdob.apply_overrides(amb, ["observer.type=eso", "observer.lumped=flux"])


@pytest.mark.parametrize("name", ["amb-robust", "ucat-real-thrust"])
def test_the_kernels_run_the_new_options(name):
    """Issue 24: the compiled loops implement these options (tests/test_kernel_amb_flux.py
    and test_kernel_ucat_limits.py compare them with the generic loop)."""
    from mjdob.kernels.select import module_for
    sc = mjdob.get_scenario(name)
    parts = build(sc)
    try:
        assert module_for(sc.plant).unsupported(parts, sc) is None
        assert kernel_for(parts, sc) is not None
    finally:
        parts.plant.close()


def test_the_flux_model_is_eq_24_plus_the_flux_errors(rng):
    p = AMBParams()
    base, flux = AMBModel(p), AMBFluxModel(p)
    x = rng.normal(size=4) * [1e-4, 1e-2, 1e-4, 1e-3] + [0, 0, 0, 1e-3]
    u, e = rng.normal(size=2), rng.normal(size=3)
    np.testing.assert_allclose(flux.dynamics(x, u, e),
                               base.dynamics(x, u, e[:1]) + [0, 0, e[1], e[2]], rtol=1e-14)
    # (25) with e3, e4 cancels them: the voltages asked put x3', x4' where (24) puts them
    v = np.array([3.0, 0.1])
    est = Estimate(w=e, derivatives=(np.zeros(3),))
    uf = flux.flat_input(x, v, est)
    ub = base.flat_input(x, v, Estimate(w=e[:1], derivatives=(np.zeros(1),)))
    np.testing.assert_allclose(flux.dynamics(x, uf, e)[2:], base.dynamics(x, ub, e[:1])[2:],
                               rtol=1e-9, atol=1e-15)


# ---- the scenarios against their twins (slow: 60-s U-CAT runs in the generic loop) -------
def _ucat_late_error(name):
    res = mjdob.run(mjdob.get_scenario(name))
    assert res.ok, res.failure
    e = res.z - res.y_ref
    return np.max(np.hypot(e[:, 0], e[:, 1])[res.t >= res.t[-1] * 2 / 3]), res


@pytest.mark.slow
def test_ucat_real_thrust_tracks_within_5_cm_and_beats_its_nodob_twin():
    err, res = _ucat_late_error("ucat-real-thrust")
    twin, _ = _ucat_late_error("ucat-real-thrust-nodob")
    assert err <= 0.05
    assert err < twin
    assert np.all(np.abs(res.u) <= LIMITS)


@pytest.mark.slow
@pytest.mark.parametrize("R", [0.05, -0.05])
def test_amb_robust_holds_an_R_error_that_puts_the_paper_design_on_its_bearings(R):
    def run(name):
        res = mjdob.run(mjdob.apply_overrides(mjdob.get_scenario(name), [f"mismatch.R={R}"]))
        late = res.t >= res.t[-1] * 2 / 3
        return np.max(np.abs(res.x[late, 0])), touchdown_summary(res)["count"]
    held, touch = run("amb-robust")
    paper, paper_touch = run("amb-paper")
    assert held <= 2e-5 and touch == 0
    assert paper > 2e-5 and paper_touch > 0


def test_the_planner_returns_the_shipped_plan_and_a_faster_circle_would_not_fit():
    from mjdob.references import plan_transfer
    from mjdob.scenarios.ucat import PLAN_GRID
    p = plan_transfer(UCATModel(UCATParams()), LIMITS, REFERENCE_FRACTION, (-4.0, 4.0, 0.0),
                      2.0, (0.0, 0.0), **PLAN_GRID)
    assert p == flyable().p
    # the next speed of the grid at the same join and turn leaves the fraction (own check)
    import dataclasses
    faster = Transfer(dataclasses.replace(p, omega=0.09))
    u = thrust_of(faster, UCATParams(), np.arange(0.0, 120.0, 0.01))
    assert np.max(np.abs(u) / LIMITS) > REFERENCE_FRACTION


def test_lumped_poles_give_the_flux_channels_their_own_error_polynomial():
    from mjdob.registry import OBSERVERS
    sc = mjdob.get_scenario("amb-robust")
    bdo = OBSERVERS["bdo"].build(sc.observer, AMBModel(sc.params))
    p = sc.params
    # force: (27)'s 200, 6400 (times m on x2); e3, e4: (s + 200)(s + 800) = s^2 + 1000 s + 160000
    np.testing.assert_allclose([bdo.L[0, 0, 1], bdo.L[1, 0, 1]], [200 * p.m, 6400 * p.m])
    np.testing.assert_allclose([bdo.L[0, 1, 2], bdo.L[1, 1, 2], bdo.L[0, 2, 3], bdo.L[1, 2, 3]],
                               [1000.0, 160000.0, 1000.0, 160000.0])
    eig = np.sort(np.linalg.eigvals(bdo.error_matrix).real)
    np.testing.assert_allclose(eig, [-800, -800, -200, -200, -160, -40], rtol=1e-9)
    with pytest.raises(ConfigError, match="observer.lumped_poles"):
        build(mjdob.apply_overrides(mjdob.get_scenario("amb-paper"),
                                    ["observer.lumped_poles=[-1.0, -2.0]"]))
    with pytest.raises(ConfigError, match="observer.lumped_poles"):
        build(mjdob.apply_overrides(sc, ["observer.lumped_poles=[-1.0]"]))


def test_the_flux_loop_linearized_holds_what_the_paper_design_loses():
    """mjdob.amb_stability on the flux-channel loop: the paper's R edge +0.575 % (docs/
    ROBUSTNESS.md) against amb-robust at +-5 %, where its rightmost pole is left of zero."""
    from mjdob.amb_stability import abscissa
    paper, robust = mjdob.get_scenario("amb-paper"), mjdob.get_scenario("amb-robust")
    for R in (0.05, -0.05):
        assert abscissa(paper, "R", R) > 0
        assert abscissa(robust, "R", R) < 0
