"""Gain design, observability and the ESO, checked against linear-algebra answers."""
import numpy as np
import pytest
import scipy.linalg

import mjdob
from mjdob.errors import ConfigError
from mjdob.observers.eso import ESO, ExtendedSystem
from mjdob.observers.gains import (bdo_error_matrix, bdo_gains, check_observable,
                                   observability_matrix, place_observer)
from mjdob.plants.base import Signals
from mjdob.plants.hvac import HVACModel, HVACParams


def double_integrator(extend_d1=True, extend_d2=True, model10=False):
    """x1' = x2 + d1, x2' = u + d2, y = x1 (the reading notes' eqs. (8)-(9)), extended with
    d1' = d2' = 0, or with the disturbance model (10): xi1' = xi2, d1 = xi1, d2 = xi2."""
    if model10:
        A = np.zeros((4, 4))
        A[0, 1] = A[0, 2] = 1.0   # x1' = x2 + xi1
        A[1, 3] = 1.0             # x2' = u + xi2
        A[2, 3] = 1.0             # xi1' = xi2
        return A, np.array([[1.0, 0, 0, 0]])
    cols = [c for c, keep in ((0, extend_d1), (1, extend_d2)) if keep]
    n = 2 + len(cols)
    A = np.zeros((n, n))
    A[0, 1] = 1.0
    for j, c in enumerate(cols):
        A[c, 2 + j] = 1.0
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    return A, C


@pytest.mark.parametrize("kw, rank, n", [
    ({}, 3, 4),                          # both disturbances: rank 3 of 4 (paper)
    ({"extend_d1": True, "extend_d2": False}, 2, 3),   # d2 = 0: still unobservable
    ({"extend_d1": False, "extend_d2": True}, 3, 3),   # d1 = 0: observable (matched)
    ({"model10": True}, 3, 4),           # disturbance model (10): still unobservable
])
def test_double_integrator_observability_matches_the_paper(kw, rank, n):
    A, C = double_integrator(**kw)
    assert A.shape == (n, n)
    assert np.linalg.matrix_rank(observability_matrix(A, C)) == rank
    if rank < n:
        with pytest.raises(ConfigError, match=f"rank {rank}, but there are {n}"):
            check_observable(A, C)
        with pytest.raises(ConfigError, match="not observable"):
            place_observer(A, C, -np.arange(1.0, n + 1))
    else:
        check_observable(A, C)


@pytest.mark.parametrize("poles", [[-1, -2, -3], [-2, -2, -2], [-1 + 1j, -1 - 1j, -4]])
def test_place_observer_puts_the_poles_where_asked(poles):
    A, C = double_integrator(extend_d1=False, extend_d2=True)
    L = place_observer(A, C, poles)
    got = np.sort_complex(np.linalg.eigvals(A - L @ C))
    assert np.allclose(got, np.sort_complex(np.array(poles, complex)), atol=1e-6)


def test_unpaired_complex_pole_is_refused():
    A, C = double_integrator(extend_d1=False)
    with pytest.raises(ConfigError, match="conjugate pairs"):
        place_observer(A, C, [-1 + 1j, -2, -3])


def test_bdo_gains_give_the_error_polynomial_of_eq6():
    g2 = np.array([[0.0], [1 / 2.5], [0.0], [0.0]])   # AMB: w enters x2' as w / m
    L = bdo_gains(g2, [-40.0, -160.0])
    assert np.allclose(L[0], [[0, 500, 0, 0]]) and np.allclose(L[1], [[0, 16000, 0, 0]])
    eig = np.sort(np.linalg.eigvals(bdo_error_matrix(L, g2)).real)
    assert np.allclose(eig, [-160, -40])


def hvac_eso(poles=(-60 / 3600, -70 / 3600, -80 / 3600), order=1):
    model = HVACModel(HVACParams())
    return model, ESO(model.extended_system(order), list(poles)[: 2 + order])


def test_eso_gain_places_hvac_poles():
    model, eso = hvac_eso()
    eig = np.sort(np.linalg.eigvals(eso.ALC).real)
    assert np.allclose(eig * 3600, [-80, -70, -60])


def equilibrium(model, u, w):
    """Steady state of eq. (21) for constant u and w (linear solve, independent of the code)."""
    p = model.p
    a = p.cp / p.C1 * u
    M = np.array([[-a - 1 / (p.C1 * p.R) - 1 / (p.C1 * p.Ro), 1 / (p.C1 * p.R)],
                  [1 / (p.C2 * p.R), -1 / (p.C2 * p.R)]])
    b = np.array([a * p.Ts + p.To / (p.C1 * p.Ro) + w, 0.0])
    return np.linalg.solve(M, -b)


def simulate_eso(eso, model, w0, slope=0.0, T=1.0, hours=12.0, u=0.2):
    """Run the nominal HVAC open loop with load w(t) = w0 + slope t, feeding x1 to the ESO;
    the plant (written out here, eq. (21) at fixed u) is propagated exactly by one matrix
    exponential of the augmented linear system, and starts at its equilibrium for w0."""
    p = model.p
    a = p.cp / p.C1 * u
    M = np.zeros((5, 5))          # state (x1, x2, w, slope, 1)
    M[0, :] = [-a - 1 / (p.C1 * p.R) - 1 / (p.C1 * p.Ro), 1 / (p.C1 * p.R), 1.0, 0.0,
               a * p.Ts + p.To / (p.C1 * p.Ro)]
    M[1, :2] = [1 / (p.C2 * p.R), -1 / (p.C2 * p.R)]
    M[2, 3] = 1.0
    Phi = scipy.linalg.expm(M * T)
    s = np.concatenate([equilibrium(model, u, w0), [w0, slope, 1.0]])
    eso.reset(s[:1], np.array([u]))
    n = int(hours * 3600 / T)
    err = np.empty(n)
    for k in range(n):
        s = Phi @ s
        eso.update(s[:1], np.array([u]), T)
        err[k] = s[2] - eso.estimate().w[0]
    return err


def test_eso_estimates_a_constant_load_exactly():
    model, eso = hvac_eso()
    err = simulate_eso(eso, model, 40 / 3600)
    assert abs(err[-1]) < 1e-6 * 40 / 3600 + 1e-12


def test_eso_lag_on_a_ramp_matches_the_linear_prediction():
    """For w = a t the error settles at e = -(A - LC)^-1 (0, 0, a): the weak observability
    the reading notes describe, predicted by linear algebra, not by the code under test."""
    model, eso = hvac_eso()
    a = 10 / 3600 / 3600   # 10 K/h per hour
    err = simulate_eso(eso, model, 0.0, slope=a)
    predicted = -np.linalg.solve(eso.ALC, np.array([0, 0, a]))[2]
    assert err[-1] == pytest.approx(predicted, rel=0.02)
    assert abs(err[-1]) > 1e-4  # the lag is real and visible, K/s


def test_eso_discretization_is_exact_for_linear_part():
    model, eso = hvac_eso()
    eso._discretize(60.0)
    assert np.allclose(eso.Phi, scipy.linalg.expm(eso.ALC * 60.0))


def test_eso_refuses_wrong_x0_size():
    model = HVACModel(HVACParams())
    with pytest.raises(ConfigError, match=r"^observer.x0: expected 3 values \(x1, x2, w\), got 2$"):
        ESO(model.extended_system(1), [-1, -2, -3], x0=[1.0, 2.0])


def test_bdo_refuses_partial_state_measurement():
    from mjdob.observers.bdo import BDO
    bdo = BDO(HVACModel(HVACParams()), [-0.01], 1)
    with pytest.raises(ConfigError, match="needs the full state measured"):
        bdo.reset(np.array([27.0]), np.zeros(1))   # HVAC measures x1 only


def test_hvac_controller_refuses_to_run_without_the_eso():
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"),
                               ["observer.type=none"])
    from mjdob.sim import build
    with pytest.raises(ConfigError, match="needs the ESO"):
        build(sc)


def test_extended_system_signals_for_higher_order():
    sys2 = HVACModel(HVACParams()).extended_system(2)
    assert sys2.signals.labels == ("x1", "x2", "w", "w'")
    assert isinstance(sys2, ExtendedSystem) and isinstance(sys2.signals, Signals)


# ---- the BDO's refusals, labels and batch shapes (mutation testing, docs/TESTING.md) ----
def test_bdo_refusals_name_the_field_and_the_numbers():
    from mjdob.observers.bdo import BDO
    from mjdob.plants.amb import AMBModel, AMBParams
    hv = HVACModel(HVACParams())
    hv_nog2 = type("NoG2", (), {"g2": None})()
    with pytest.raises(ConfigError, match=r"^observer.type: 'bdo' needs a nominal model with "
                       r"constant g2 \(disturbance entering linearly\); NoG2 has none$"):
        BDO(hv_nog2, [-1.0], 1)
    amb = AMBModel(AMBParams())
    with pytest.raises(ConfigError, match=r"^observer.poles: order 2 needs 2 poles, got 1 "
                       r"\(\[-40.0\]\)$"):
        BDO(amb, [-40.0], 2)
    with pytest.raises(ConfigError, match=r"^observer.x0: expected 2 initial estimates "
                       r"\(w, w', ... per channel\), got 3$"):
        BDO(amb, [-40.0, -160.0], 2, x0=[0.0, 0.0, 0.0])
    bdo = BDO(hv, [-0.01], 1)
    for y0, got in ((np.array(27.0), 1), (np.array([27.0, 1.0, 2.0]), 3)):
        with pytest.raises(ConfigError, match=rf"^observer.type: 'bdo' needs the full state "
                           rf"measured \(2 values\), but the plant measures {got}$"):
            bdo.reset(y0, np.zeros(1))


def test_bdo_labels_units_and_float_estimates():
    from mjdob.observers.bdo import BDO, build_bdo
    from mjdob.observers.spec import ObserverSpec
    from mjdob.plants.amb import AMBModel, AMBParams
    amb = AMBModel(AMBParams())
    b3 = BDO(amb, [-40.0, -50.0, -60.0], 3)
    assert b3.signals.labels == ("w_hat", "w_hat'", "w_hat''")
    assert b3.signals.units == ("N", "N/s", "N/s^2")
    b1 = BDO(amb, [-40.0], 1, x0=[1])           # an int x0 still gives float estimates
    b1.reset(np.array([0, 0, 0, 1]), np.zeros(2))
    assert b1.estimate().w.dtype == np.float64 and b1.estimate().w[0] == 1.0
    # build_bdo passes the spec's x0 through
    obs = build_bdo(ObserverSpec(type="bdo", poles=(-40.0, -160.0), order=2, x0=(0.3, -2.0)),
                    amb)
    obs.reset(np.array([1e-4, 0.0, 0.0, 5e-4]), np.zeros(2))
    assert obs.estimate().w[0] == 0.3 and obs.estimate().derivatives[0][0] == -2.0


def test_stacked_bdo_reset_gives_one_estimate_per_member():
    from mjdob.observers.bdo import BDO
    from mjdob.plants.amb import AMBModel, AMBParams
    amb = AMBModel(AMBParams())
    stacked = BDO.stack([BDO(amb, [-40.0, -160.0], 2, x0=[0.1 * i, 0.0]) for i in range(3)])
    y0 = np.tile([1e-4, 0.0, 0.0, 5e-4], (3, 1))
    stacked.reset(y0, np.zeros((3, 2)))
    assert stacked.w_hat.shape == (3, 2, 1)
    np.testing.assert_array_equal(stacked.estimate().w[:, 0], [0.0, 0.1, 0.2])


def test_eso_refuses_a_nominal_model_without_observer_form():
    from mjdob.observers.eso import build_eso
    from mjdob.observers.spec import ObserverSpec
    from mjdob.plants.amb import AMBModel, AMBParams
    with pytest.raises(ConfigError, match=r"^observer.type: 'eso' needs a nominal model in "
                       r"observer form; AMBModel provides no extended_system\(\)$"):
        build_eso(ObserverSpec(type="eso", poles=(-1.0,) * 5), AMBModel(AMBParams()))


def test_stacking_esos_discretized_for_different_periods():
    """Members that ran at different periods are discretized again for the batch: the
    stacked step equals each member's own step."""
    model = HVACModel(HVACParams())
    poles = [-60 / 3600, -70 / 3600, -80 / 3600]
    a, b = ESO(model.extended_system(1), poles), ESO(model.extended_system(1), poles)
    for eso, T in ((a, 1.0), (b, 2.0)):
        eso.reset(np.array([27.0]), np.array([0.1]))
        eso.update(np.array([26.9]), np.array([0.1]), T)
    stacked = ESO.stack([a, b])
    y0, y1, u = np.array([[27.0], [25.0]]), np.array([[26.0], [24.5]]), np.array([[0.1], [0.2]])
    stacked.reset(y0, u)
    stacked.update(y1, u, 5.0)
    for i, eso in enumerate((a, b)):
        eso.reset(y0[i], u[i])
        eso.update(y1[i], u[i], 5.0)
        np.testing.assert_allclose(stacked.x_hat[i], eso.x_hat, rtol=1e-13)


def test_gain_design_refusals_name_the_field():
    A, C = double_integrator(extend_d1=False, extend_d2=True)
    with pytest.raises(ConfigError, match=r"^observer.poles: expected 3 poles, got 2 "):
        place_observer(A, C, [-1.0, -2.0])
    with pytest.raises(ConfigError, match=r"^observer.poles: every pole must have a negative"):
        place_observer(A, C, [-1.0, -2.0, 0.5])
    with pytest.raises(ConfigError, match=r"^observer: g2 \(4x2\) must have full column rank 2 "
                       r"for the BDO: some disturbances do not act on the state independently$"):
        bdo_gains(np.array([[0, 0], [1.0, 2.0], [0, 0], [0, 0]]), [-1.0])
    with pytest.raises(ConfigError, match=r"^observer.poles: every pole must have a negative"):
        bdo_gains(np.array([[0.0], [1.0]]), [1.0])


def test_place_observer_with_two_outputs():
    """Two measured outputs take scipy's place_poles branch: the poles land where asked."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0, -1.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    poles = [-1.0, -2.0, -3.0, -4.0]
    L = place_observer(A, C, poles)
    assert L.shape == (4, 2)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - L @ C).real), [-4, -3, -2, -1],
                               atol=1e-8)


def test_one_eso_broadcasts_over_a_leading_batch_axis():
    """A single ESO reset with (B, p) measurements runs B copies: each row as its own."""
    model = HVACModel(HVACParams())
    poles = [-60 / 3600, -70 / 3600, -80 / 3600]
    eso = ESO(model.extended_system(1), poles, x0=[26.0, 26.0, 0.001])
    y0, y1, u = np.array([[27.0], [25.0]]), np.array([[26.0], [24.5]]), np.array([[0.1], [0.2]])
    eso.reset(y0, u)
    assert eso.x_hat.shape == (2, 3)
    eso.update(y1, u, 60.0)
    for i in range(2):
        one = ESO(model.extended_system(1), poles, x0=[26.0, 26.0, 0.001])
        one.reset(y0[i], u[i])
        one.update(y1[i], u[i], 60.0)
        np.testing.assert_allclose(eso.x_hat[i], one.x_hat, rtol=1e-13)


def test_check_poles_refusals_word_for_word():
    from mjdob.observers.gains import check_poles
    with pytest.raises(ConfigError, match=r"^f: expected a list of poles \(1/s\), got 'abc'$"):
        check_poles("f", "abc")
    with pytest.raises(ConfigError, match=r"^f: expected 3 poles, got 2 \(\[-1.0, -2.0\]\)$"):
        check_poles("f", [-1.0, -2.0], 3)
    with pytest.raises(ConfigError, match=r"^f: poles must be finite, got \[-1.0, nan\]$"):
        check_poles("f", [-1.0, float("nan")])
    for bad in ([0.0, -1.0], [-1.0, 0.5], [-1.0, 1.0]):     # 0 is not stable either
        with pytest.raises(ConfigError, match=r"^f: every pole must have a negative real part "
                           rf"\(a stable error system\), got \[{bad[0]}, {bad[1]}\]$"):
            check_poles("f", bad)
    np.testing.assert_array_equal(check_poles("f", [-1e-9, -2.0]), [-1e-9, -2.0])
    np.testing.assert_array_equal(check_poles("f", [-1 + 2j, -1 - 2j]), [-1 + 2j, -1 - 2j])


def test_unobservable_and_ill_conditioned_designs_are_refused_word_for_word():
    A, C = double_integrator()
    with pytest.raises(ConfigError, match=r"^observer: the extended system is not observable: "
                       r"observability matrix has rank 3, but there are 4 \(extended\) states; "
                       r"an observer cannot estimate them all from this output$"):
        check_observable(A, C)
    # HVAC order 2 with poles at -100..-130 1/s, seven decades faster than the plant: the
    # polynomial's condition number is 1.7e12, 190 times the limit 1e-6 / u = 9.0e9 (so
    # no BLAS's rounding can move it across), and the design is refused on it; the same
    # poles a thousand times slower (condition 1.7e6, 5000 times below) are placed
    s = HVACModel(HVACParams()).extended_system(2)
    with pytest.raises(ConfigError, match=r"^observer.poles: placement is ill-conditioned "
                       r"\(asked \[-100.0, -110.0, -120.0, -130.0\]: its polynomial has "
                       r"condition number 1.7e\+12, above 9e\+09, so rounding alone moves "
                       r"it by more than 1e-06\); choose poles further apart or better scaled$"):
        place_observer(s.A, s.C, [-100.0, -110.0, -120.0, -130.0])
    L = place_observer(s.A, s.C, [-0.1, -0.11, -0.12, -0.13])
    np.testing.assert_allclose(np.poly(s.A - L @ s.C), np.poly([-0.1, -0.11, -0.12, -0.13]),
                               rtol=1e-6)


def exact_char_poly(F):
    """Coefficients of det(sI - F) for the double matrix F, in exact rational arithmetic
    (Faddeev-LeVerrier over Fractions): no rounding, no BLAS."""
    from fractions import Fraction
    n = F.shape[0]
    M = [[Fraction(float(v)) for v in row] for row in F]
    B = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    c = [Fraction(1)]
    for k in range(1, n + 1):
        FB = [[sum(M[i][m] * B[m][j] for m in range(n)) for j in range(n)] for i in range(n)]
        c.append(-sum(FB[i][i] for i in range(n)) / k)
        B = [[FB[i][j] + (c[-1] if i == j else 0) for j in range(n)] for i in range(n)]
    return np.array([float(v) for v in c])


def test_a_badly_scaled_design_is_placed_to_1e_7_not_to_ackermanns_cond_o_u():
    """HVAC order 3 with poles at -1e-3..-1.8e-3 1/s: the observability matrix has
    condition ~6e13, so Ackermann's gain alone placed the polynomial only to 2e-6 of its
    coefficients (refused, or not, by the BLAS's rounding); with the refinement step the
    exact polynomial of the double A - L C is within 1e-7."""
    s = HVACModel(HVACParams()).extended_system(3)
    poles = [-0.001, -0.0012, -0.0014, -0.0016, -0.0018]
    L = place_observer(s.A, s.C, poles)
    want = np.poly(poles)
    got = exact_char_poly(s.A - L @ np.atleast_2d(s.C))
    assert np.max(np.abs(got - want) / np.abs(want)) < 1e-7


def test_the_condition_number_of_a_2x2_polynomial_is_its_closed_form():
    """det(sI - F) = s^2 - (a + d) s + (a d - b c): relative perturbations of the entries
    move c1 by at most (|a| + |d|) and c2 by 2 (|a d| + |b c|), per unit of scale."""
    from mjdob.observers.gains import coefficient_condition
    a, b, c, d = -3.0, 1e3, -2e-3, -5.0     # badly scaled: balancing must not change it
    F = np.array([[a, b], [c, d]])
    coeffs = np.array([1.0, -(a + d), a * d - b * c])
    scale = np.array([1.0, 0.5, 4.0])
    want = max((abs(a) + abs(d)) / scale[1], 2 * (abs(a * d) + abs(b * c)) / scale[2])
    assert coefficient_condition(F, scale, coeffs) == pytest.approx(want, rel=1e-12)


def test_one_bdo_broadcasts_over_a_leading_batch_axis():
    from mjdob.observers.bdo import BDO
    from mjdob.plants.amb import AMBModel, AMBParams
    amb = AMBModel(AMBParams())
    bdo = BDO(amb, [-40.0, -160.0], 2, x0=[0.2, -1.0])
    y0 = np.array([[1e-4, 0.0, 0.0, 5e-4], [2e-4, 1e-3, 0.0, 5e-4]])
    bdo.reset(y0, np.zeros((2, 2)))
    assert bdo.w_hat.shape == (2, 2, 1)
    np.testing.assert_array_equal(bdo.estimate().w[:, 0], [0.2, 0.2])


def chain_of_integrators(order):
    """x' = w, y = x, with w modelled as a polynomial of degree ``order - 1``: the extended
    state (x, w, w', ..., w^(order-1)) is a chain of order + 1 integrators."""
    N = order + 1
    A = np.diag(np.ones(N - 1), 1)
    C = np.eye(1, N)
    labels = ("x", "w") + tuple("w" + "'" * i for i in range(1, order))
    return ExtendedSystem(A=A, C=C, g=lambda y, u: np.zeros(np.shape(y)[:-1] + (N,)),
                          n=1, rho=1, order=order,
                          signals=Signals(labels, ("m",) + ("m/s",) * order))


def test_an_order_3_eso_reports_each_derivative_from_its_own_state():
    # x_hat = (x, w, w', w''): the estimate's derivatives are w' and w'' in that order
    eso = ESO(chain_of_integrators(3), [-1.0, -2.0, -3.0, -4.0], x0=[5.0, 7.0, 11.0, 13.0])
    eso.reset(np.array([5.0]), np.zeros(1))
    est = eso.estimate()
    assert est.x.tolist() == [5.0] and est.w.tolist() == [7.0]
    assert [d.tolist() for d in est.derivatives] == [[11.0], [13.0]]
    # started on the truth of a ramp y = 5 + 7 t (w = 7, w' = w'' = 0), the observer's
    # error stays zero over an exact step with y held first-order (a line between samples)
    eso = ESO(chain_of_integrators(3), [-1.0, -2.0, -3.0, -4.0], x0=[5.0, 7.0, 0.0, 0.0],
              hold="foh")
    eso.reset(np.array([5.0]), np.zeros(1))
    T = 0.01
    eso.update(np.array([5.0 + 7.0 * T]), np.zeros(1), T)
    est = eso.estimate()
    np.testing.assert_allclose(np.r_[est.x, est.w, np.ravel(est.derivatives)],
                               [5.0 + 7.0 * T, 7.0, 0.0, 0.0], atol=1e-12)


def test_an_integer_eso_x0_gives_float_estimates_from_the_start():
    eso = ESO(chain_of_integrators(1), [-1.0, -2.0], x0=[1, 2])
    assert eso.x0.dtype == np.float64
    eso.reset(np.array([1.0]), np.zeros(1))
    est = eso.estimate()
    assert est.w.dtype == np.float64 and est.x.dtype == np.float64


def test_the_placement_check_is_relative_for_designs_with_small_coefficients(monkeypatch):
    # poles at -1e-4 .. -3e-4 /s: characteristic coefficients 6e-4, 1.1e-7, 6e-12. A gain
    # 0.1 % off must be refused (the check compares coefficients relative to their own
    # size, so small designs are held to the same 1e-6 as large ones); the exact gain passes.
    from mjdob.observers import gains
    A = np.diag([1.0, 1.0], 1)
    C = np.eye(1, 3)
    poles = [-1e-4, -2e-4, -3e-4]
    L = place_observer(A, C, poles)
    np.testing.assert_allclose(np.poly(A - L @ C), [1.0, 6e-4, 1.1e-7, 6e-12], rtol=1e-9)
    exact = gains._gain
    monkeypatch.setattr(gains, "_gain", lambda *a: exact(*a) * (1.0 + 1e-3))
    with pytest.raises(ConfigError, match=r"^observer.poles: placement failed \(asked "):
        place_observer(A, C, poles)


def test_observer_spec_refusals_name_the_field_word_for_word():
    from mjdob.observers.spec import MAX_ORDER, ObserverSpec
    with pytest.raises(ConfigError, match=rf"^obs.order: must be 1..{MAX_ORDER} \(the number "
                       r"of estimated disturbance derivatives, w .. w\^\(k-1\); beyond 4 they "
                       r"are peaking and rounding\), got 5$"):
        ObserverSpec(type="bdo", poles=(-1.0,) * 5, order=5).validate("obs")
    for bad in (0, -1):
        with pytest.raises(ConfigError, match=rf"^obs.order: .*got {bad}$"):
            ObserverSpec(type="bdo", order=bad).validate("obs")
    for k in (1, MAX_ORDER):
        ObserverSpec(type="bdo", poles=(-1.0,) * k, order=k).validate("obs")
    cases = [({"type": "magic"}, r"^obs.type: "), ({"form": "magic"}, r"^obs.form: "),
             ({"hold": "magic"}, r"^obs.hold: "),
             ({"poles": (float("nan"),)}, r"^obs.poles: "),
             ({"x0": (float("inf"),)}, r"^obs.x0: ")]
    for kw, msg in cases:
        with pytest.raises(ConfigError, match=msg):
            ObserverSpec(**{"type": "bdo", "poles": (-1.0,), **kw}).validate("obs")
