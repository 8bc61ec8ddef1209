"""The discrete observer forms one step at a time, and their refusals word for word.

- one ESO step of every form and hold against a Radau integration (rtol 1e-12) of the
  observer's own ODE, with a nonlinearity ``g`` that depends on ``y`` (so the hold of y in
  ``g`` matters, which the double-integrator tests of test_discrete_observers cannot see);
  the current form's prediction integrated the same way, its gain checked by the
  eigenvalues of ``(I - Lc C) e^{AT}``;
- the order-3 BDO's discrete chain against ``expm`` and the mean of a polynomial, and
  the BDO invariant ``w_hat = z + L_stack x`` of the module docstring in both forms;
- each form's and hold's refusal with the field, the bound and the value.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from mjdob.errors import ConfigError
from mjdob.observers.bdo import BDO, build_bdo
from mjdob.observers.eso import ESO
from mjdob.observers.gains import (check_observable_discrete, check_poles_z, discrete_poles,
                                   place_observer_z)
from mjdob.observers.spec import ObserverSpec
from mjdob.plants.amb import AMBModel, AMBParams
from mjdob.signals import ExtendedSystem, Signals

T = 0.2
A3 = np.eye(3, k=1)                     # x1' = x2 + g1, x2' = w + g2, w' = 0
C3 = np.array([[1.0, 0.0, 0.0]])
POLES = [-2.0, -3.0, -4.0]


def g(y, u):
    """Depends on y (0.3 sin y on x1') and on u (0.5 u on x2')."""
    y, u = np.asarray(y, float), np.asarray(u, float)
    out = np.zeros(np.broadcast_shapes(y.shape[:-1], u.shape[:-1]) + (3,))
    out[..., 0] = 0.3 * np.sin(y[..., 0])
    out[..., 1] = 0.5 * u[..., 0]
    return out


SYSTEM = ExtendedSystem(A3, C3, g, 2, 1, 1, Signals(("x1", "x2", "w"), ("m", "m/s", "m/s^2")))
X0 = np.array([0.3, -0.2, 0.5])
Y0, Y1, U = np.array([0.4]), np.array([0.9]), np.array([0.7])


def held(hold, v):
    """The observer's input over the period, s in [0, T], as the hold sees it: ``v(y)``
    at the midpoint sample or at y_{k-1} (held), or first-order from ``v(y_{k-1})`` to
    ``v(y_k)`` (the ESO interpolates its input, ``g`` included, not y alone)."""
    v0, v1 = v(Y0), v(Y1)
    return {"midpoint": lambda s: v(0.5 * (Y0 + Y1)), "zoh": lambda s: v0,
            "foh": lambda s: v0 + (v1 - v0) * s / T}[hold]


def integrate(rhs):
    sol = scipy.integrate.solve_ivp(rhs, (0.0, T), X0, method="Radau", rtol=1e-12,
                                    atol=1e-14)
    return sol.y[:, -1]


@pytest.mark.parametrize("hold", ["midpoint", "zoh", "foh"])
def test_one_predictive_eso_step_is_its_ode_integrated(hold):
    eso = ESO(SYSTEM, POLES, x0=X0, hold=hold)
    eso.reset(Y0, U)
    eso.update(Y1, U, T)
    v = held(hold, lambda y: g(y, U) + eso.L @ y)
    want = integrate(lambda s, x: (A3 - eso.L @ C3) @ x + v(s))
    np.testing.assert_allclose(eso.x_hat, want, rtol=0, atol=1e-11)


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_one_current_eso_step_is_the_integrated_prediction_corrected(hold):
    eso = ESO(SYSTEM, POLES, x0=X0, form="current", hold=hold)
    eso.reset(Y0, U)
    eso.update(Y1, U, T)
    v = held(hold, lambda y: g(y, U))
    pred = integrate(lambda s, x: A3 @ x + v(s))
    want = pred + eso.Lc @ (Y1 - C3 @ pred)
    np.testing.assert_allclose(eso.x_hat, want, rtol=0, atol=1e-11)
    Ad = scipy.linalg.expm(A3 * T)
    got = np.sort(np.linalg.eigvals((np.eye(3) - eso.Lc @ C3) @ Ad).real)
    np.testing.assert_allclose(got, np.sort(np.exp(np.array(POLES) * T)), rtol=1e-9)


def test_a_stacked_current_eso_reset_with_one_measurement_gives_each_member_its_start():
    from mjdob.plants.hvac import HVACModel, HVACParams
    system = HVACModel(HVACParams()).extended_system(1)
    starts = ([27.0, 27.0, 0.0], [26.0, 25.0, 1e-3])
    st = ESO.stack([ESO(system, [-0.02, -0.025, -0.03], x0=x0, form="current")
                    for x0 in starts])
    st.reset(np.array([27.0]), np.array([0.5]))   # one (p,) measurement for the batch
    np.testing.assert_array_equal(st.x_hat, starts)


def test_the_current_esos_poles_and_poles_z_are_checked_at_construction():
    with pytest.raises(ConfigError) as err:
        ESO(SYSTEM, [-1.0, -2.0], form="current")
    assert str(err.value) == "observer.poles: expected 3 poles, got 2 ([-1.0, -2.0])"
    with pytest.raises(ConfigError) as err:
        ESO(SYSTEM, [-1.0, 2.0, -3.0], form="current")
    assert str(err.value).startswith("observer.poles: every pole must have a negative real")
    # poles_z, when given, is the design: a wrong count is refused even with good poles
    with pytest.raises(ConfigError) as err:
        ESO(SYSTEM, POLES, form="current", poles_z=[0.5])
    assert str(err.value) == "observer.poles_z: expected 3 poles, got 1 ([0.5])"
    eso = ESO(SYSTEM, [], form="current", poles_z=[0.1, 0.2, 0.3])
    eso.reset(Y0, U)
    eso.update(Y1, U, T)
    Ad = scipy.linalg.expm(A3 * T)
    got = np.sort(np.linalg.eigvals((np.eye(3) - eso.Lc @ C3) @ Ad).real)
    np.testing.assert_allclose(got, [0.1, 0.2, 0.3], atol=1e-12)


@pytest.mark.parametrize("make", [
    lambda: ESO(SYSTEM, POLES, poles_z=[0.5, 0.5, 0.5]),
    lambda: BDO(AMBModel(AMBParams()), [-40.0], 1, poles_z=[0.5])])
def test_poles_z_with_the_predictive_form_is_refused_word_for_word(make):
    with pytest.raises(ConfigError) as err:
        make()
    assert str(err.value) == ("observer.poles_z: only the 'current' form is designed in "
                              "discrete time; the 'predictive' form takes observer.poles")


def test_unknown_forms_and_holds_are_refused_word_for_word():
    with pytest.raises(ConfigError) as err:
        ESO(SYSTEM, POLES, form="exact")
    assert str(err.value) == "observer.form: unknown value 'exact'; allowed: current, predictive"
    with pytest.raises(ConfigError) as err:
        ESO(SYSTEM, POLES, form="current", hold="midpoint")
    assert str(err.value) == ("observer.hold: 'midpoint' is not available with form "
                              "'current'; allowed: zoh, foh")


# ---- z-plane poles ---------------------------------------------------------------------
@pytest.mark.parametrize("poles, n, message", [
    ("abc", None, "f: expected a list of z-plane poles, got 'abc'"),
    ([0.5, 0.2], 3, "f: expected 3 poles, got 2 ([0.5, 0.2])"),
    ([0.5, float("nan")], None, "f: poles must be finite, got [0.5, nan]"),
    ([0.5, -1.0], None, "f: every z-plane pole must lie inside the unit circle (|z| < 1, a "
                        "stable discrete error system), got [0.5, -1.0]"),
    ([0.5 + 0.1j, 0.3], None, "f: complex poles must come in conjugate pairs, got "
                              "[(0.5+0.1j), 0.3]"),
])
def test_z_plane_pole_refusals_word_for_word(poles, n, message):
    with pytest.raises(ConfigError) as err:
        check_poles_z("f", poles, n)
    assert str(err.value) == message


def test_z_plane_poles_come_back_flat_and_complex_with_pairs_accepted_to_rounding():
    p = check_poles_z("f", [[0.5], [0.25]])
    assert p.shape == (2,) and p.dtype == complex
    # a pair conjugate to 1e-9 (1e-9 of the polynomial's largest coefficient, 1.82, is
    # the tolerance: here the imaginary part of c1 is 1e-9) is a pair
    p = check_poles_z("f", [0.9 + 0.1j, 0.9 - 0.1j + 1e-9j])
    assert p.size == 2
    with pytest.raises(ConfigError, match="conjugate pairs"):
        check_poles_z("f", [0.9 + 0.1j, 0.9 - 0.1j + 3e-9j])


def test_discrete_poles_name_the_field_they_came_from():
    with pytest.raises(ConfigError) as err:
        discrete_poles([0.5], [0.1, 0.2], T, 3)
    assert str(err.value) == "observer.poles_z: expected 3 poles, got 2 ([0.1, 0.2])"
    with pytest.raises(ConfigError) as err:
        discrete_poles([-1.0, -2.0], None, T, 3)
    assert str(err.value) == "observer.poles: expected 3 poles, got 2 ([-1.0, -2.0])"
    with pytest.raises(ConfigError) as err:
        discrete_poles([-1.0, 2.0], None, T, 2)
    assert str(err.value).startswith("observer.poles: every pole must have a negative real")
    # a pole so slow that exp(s T) rounds to 1: refused under the mapped name
    with pytest.raises(ConfigError) as err:
        discrete_poles([-1e-20, -1.0], None, T, 2)
    assert str(err.value).startswith("observer.poles (mapped z = exp(s T)): every z-plane "
                                     "pole must lie inside the unit circle")
    np.testing.assert_allclose(discrete_poles([-1.0, -2.0], None, T, 2),
                               np.exp([-T, -2 * T]), rtol=1e-15)


def test_place_observer_z_refusals_word_for_word(monkeypatch):
    Ad = scipy.linalg.expm(A3 * T)
    with pytest.raises(ConfigError) as err:
        place_observer_z(Ad, C3, [0.1, 0.2], T)
    assert str(err.value) == "observer.poles_z: expected 3 poles, got 2 ([0.1, 0.2])"
    osc = scipy.linalg.expm(np.array([[0.0, 2.0], [-2.0, 0.0]]) * (math.pi / 2))
    with pytest.raises(ConfigError) as err:
        place_observer_z(osc, np.array([[1.0, 0.0]]), [0.1, 0.2], math.pi / 2)
    assert str(err.value) == ("observer: the extended system sampled at T = 1.5708 s is not "
                              "observable: the discrete observability matrix [C; C Ad; ...] "
                              "has rank 1, but there are 2 (extended) states; choose another "
                              "dt_control or another observer")
    with pytest.raises(ConfigError) as err:
        check_observable_discrete(osc, np.array([[1.0, 0.0]]), 0.5, what="chain")
    assert "observer: the chain sampled at T = 0.5 s" in str(err.value)
    with pytest.raises(ConfigError) as err:
        check_observable_discrete(osc, np.array([[1.0, 0.0]]), 0.5)
    assert str(err.value).startswith("observer: the extended system sampled at T = 0.5 s")
    from mjdob.observers import gains
    exact = gains._gain
    monkeypatch.setattr(gains, "_gain", lambda *a: exact(*a) * (1.0 + 1e-3))
    with pytest.raises(ConfigError) as err:
        place_observer_z(Ad, C3, [0.1, 0.2, 0.3], T)
    assert str(err.value).startswith("observer.poles_z: placement at T = 0.2 s failed "
                                     "(asked [0.1, 0.2, 0.3], got [0.")
    assert "np." not in str(err.value)


def test_the_z_placement_check_holds_the_placed_polynomial_to_its_bound(monkeypatch):
    """A gain scaled so that the placed polynomial is off by 0.5 and by 1.2 times the
    bound (1e-6 + 100 kappa u) (1 + max |c_i|) (the error measured here, from the scaled
    gain): the first is accepted, the second refused as a failed placement."""
    from mjdob.observers import gains
    Ad = scipy.linalg.expm(A3 * T)
    CA = C3 @ Ad
    z = [0.1, 0.2, 0.3]
    L = place_observer_z(Ad, C3, z, T)
    want = np.real(np.poly(z))
    size = 1 + np.max(np.abs(want))
    kappa = gains.coefficient_condition(Ad - L @ CA, np.full(4, size), want)
    bound = (1e-6 + 100 * kappa * 2.0 ** -53) * size
    assert gains.residual_bound(kappa) * size == pytest.approx(bound, rel=1e-12)

    def error(scale):
        return np.max(np.abs(np.real(np.poly(Ad - L * scale @ CA)) - want))
    unit = error(1 + 1e-6) / 1e-6          # the error per unit of relative gain change
    exact = gains._gain
    for factor, refused in ((0.5, False), (1.2, True)):
        scale = 1 + factor * bound / unit
        assert error(scale) == pytest.approx(factor * bound, rel=0.05)
        monkeypatch.setattr(gains, "_gain", lambda *a, s=scale: exact(*a) * s)
        if refused:
            with pytest.raises(ConfigError, match="placement at T = 0.2 s failed"):
                place_observer_z(Ad, C3, z, T)
        else:
            place_observer_z(Ad, C3, z, T)


def test_a_current_eso_with_two_outputs_places_its_poles_with_both():
    C2 = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    system = ExtendedSystem(A3, C2, lambda y, u: np.zeros(np.shape(y)[:-1] + (3,)), 2, 1, 1,
                            Signals(("x1", "x2", "w"), ("m", "m/s", "m/s^2")))
    eso = ESO(system, [], form="current", poles_z=[0.1, 0.2, 0.3])
    eso.reset(np.zeros(2), np.zeros(1))
    eso.update(np.array([0.1, 0.2]), np.zeros(1), T)
    assert eso.Lc.shape == (3, 2)
    Ad = scipy.linalg.expm(A3 * T)
    got = np.sort(np.linalg.eigvals((np.eye(3) - eso.Lc @ C2) @ Ad).real)
    np.testing.assert_allclose(got, [0.1, 0.2, 0.3], atol=1e-12)


# ---- BDO ---------------------------------------------------------------------------------
AMB = AMBModel(AMBParams())


def test_the_order_3_bdo_chain_is_the_exact_sampled_polynomial():
    """Phi = e^{S T}, H = the mean over the period of (w, w', w''): [1, T/2, T^2/6], and
    the error matrix Phi - Lc H has the mapped poles."""
    poles = [-40.0, -50.0, -60.0]
    Tb = 1e-3
    bdo = BDO(AMB, poles, 3, form="current")
    bdo.discretize(Tb)
    np.testing.assert_allclose(bdo.Phi, scipy.linalg.expm(np.eye(3, k=1) * Tb), rtol=1e-15,
                               atol=1e-18)
    np.testing.assert_allclose(bdo.H, [[1.0, Tb / 2, Tb ** 2 / 6]], rtol=1e-15)
    got = np.sort(np.linalg.eigvals(bdo.Phi - bdo.Lc @ bdo.H).real)
    np.testing.assert_allclose(got, np.sort(np.exp(np.array(poles) * Tb)), rtol=1e-9)


@pytest.mark.parametrize("form", ["predictive", "current"])
def test_bdo_estimates_are_z_plus_the_gains_times_the_state_in_both_forms(form):
    bdo = BDO(AMB, [-40.0, -50.0], 2, x0=[0.1, -0.2], form=form)
    x0 = np.array([1e-4, 2e-4, 0.0, 5e-4])
    bdo.reset(x0, np.zeros(2))
    for k in range(1, 4):
        x = x0 + k * np.array([1e-5, -2e-5, 3e-4, 1e-5])
        bdo.update(x, np.array([0.1, 0.2]), 1e-3)
        np.testing.assert_allclose(bdo.w_hat.reshape(-1),
                                   bdo.z.reshape(-1) + bdo.L_stack @ x, rtol=1e-12, atol=1e-15)


def test_bdo_current_form_designs_and_refusals():
    # one z-plane pole for an order-1 observer is a design in z (no continuous poles needed)
    bdo = BDO(AMB, [], 1, form="current", poles_z=[0.25])
    bdo.discretize(1e-3)
    np.testing.assert_allclose(np.linalg.eigvals(bdo.Phi - bdo.Lc @ bdo.H), [0.25])
    with pytest.raises(ConfigError) as err:
        BDO(AMB, [-40.0], 2, form="current")
    assert str(err.value) == "observer.poles: order 2 needs 2 poles, got 1 ([-40.0])"
    with pytest.raises(ConfigError) as err:
        BDO(AMB, [-40.0, 5.0], 2, form="current")
    assert str(err.value).startswith("observer.poles: every pole must have a negative real")
    with pytest.raises(ConfigError) as err:
        BDO(AMB, [], 2, form="current", poles_z=[0.5, 1.5])
    assert str(err.value).startswith("observer.poles_z: every z-plane pole must lie inside")
    with pytest.raises(ConfigError) as err:       # at construction, not at the first step
        BDO(AMB, [], 2, form="current", poles_z=[0.5])
    assert str(err.value) == "observer.poles_z: expected 2 poles, got 1 ([0.5])"


def test_build_bdo_passes_the_hold_and_the_z_poles():
    spec = ObserverSpec(type="bdo", poles=(), order=1, form="current", poles_z=(0.25,),
                        hold="zoh")
    bdo = build_bdo(spec, AMB)
    assert (bdo.form, bdo.hold, bdo.design_in_z) == ("current", "zoh", True)
    np.testing.assert_array_equal(bdo.design_poles, [0.25])
    zoh = build_bdo(ObserverSpec(type="bdo", poles=(-40.0,), order=1, hold="zoh"), AMB)
    assert zoh.hold == "zoh"
    # the zoh drift is f(x_{k-1}) alone: one step against that formula
    x0, x1, u = np.array([1e-4, 2e-4, 0.0, 5e-4]), np.array([1.2e-4, 1e-4, 3e-4, 5e-4]), \
        np.array([0.1, 0.2])
    zoh.reset(x0, u)
    zoh.update(x1, u, 1e-3)
    F = AMB.dynamics(x0, u, np.zeros(1))
    L = zoh.L_stack
    want = (-L @ x0) + 1e-3 * (-L @ F) + L @ x1      # z after the step, plus L x1
    np.testing.assert_allclose(zoh.w_hat.reshape(-1), want, rtol=1e-12)


def test_a_stacked_bdo_reset_with_one_state_gives_each_member_its_start():
    st = BDO.stack([BDO(AMB, [-40.0], 1, x0=[0.5]), BDO(AMB, [-60.0], 1, x0=[-0.5])])
    st.reset(np.array([1e-4, 2e-4, 0.0, 5e-4]), np.zeros(2))
    np.testing.assert_array_equal(st.w_hat.reshape(-1), [0.5, -0.5])


def test_s_plane_pairs_are_held_to_1e_9_of_the_polynomial_and_refused_word_for_word():
    """(s + 1 - j)(s + 1 + j) = s^2 + 2 s + 2: a pair conjugate to 1e-9 gives c1 an
    imaginary part of 1e-9, inside 1e-9 * max |c| = 2e-9; one to 3e-9 is refused."""
    from mjdob.observers.gains import check_poles
    assert check_poles("f", [-1 + 1j, -1 - 1j + 1e-9j]).size == 2
    with pytest.raises(ConfigError) as err:
        check_poles("f", [-1 + 1j, -1 - 1j + 3e-9j])
    assert str(err.value) == ("f: complex poles must come in conjugate pairs, got "
                              f"[(-1+1j), {complex(-1, -1 + 3e-9)!r}]")


def test_build_eso_passes_the_initial_state_and_the_form():
    from mjdob.observers.eso import build_eso
    from mjdob.plants.hvac import HVACModel, HVACParams
    spec = ObserverSpec(type="eso", poles=(-0.02, -0.025, -0.03), x0=(26.0, 25.0, 1e-3),
                        form="current", hold="foh")
    eso = build_eso(spec, HVACModel(HVACParams()))
    assert eso.x0.tolist() == [26.0, 25.0, 1e-3]
    assert (eso.form, eso.hold) == ("current", "foh")
