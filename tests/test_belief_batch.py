"""The belief side on a leading batch axis: every nominal model, observer, controller and
reference stacked from B >= 3 members with different parameters and states gives, member
by member, what the single object gives (to 1e-13; in practice the same bits); event masks
and latching are per member; the BDO's block-matrix step is the per-chain formula of eq.
(4) and follows the error system (6) exactly on a linear toy."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.linalg

from mjdob.controllers.event import (EventFlatness, derivative_table, fit_plan, fit_plans,
                                     neg_powers, plan_derivatives, plan_values)
from mjdob.controllers.flatness import (FeedbackLinearization, GuardedFlatness, GuardFailure,
                                        gains_from_poles)
from mjdob.errors import PlantFailure
from mjdob.observers.bdo import BDO
from mjdob.observers.eso import ESO
from mjdob.observers.gains import bdo_error_matrix, bdo_gains
from mjdob.controllers.hvac_flatness import HVACFlatness
from mjdob.plants import hvac
from mjdob.plants.amb import AMBModel, AMBParams
from mjdob.plants.hvac import HVACModel, HVACParams
from mjdob.plants.ucat import UCATModel, UCATParams
from mjdob.references import Circle, CircleParams, Constant, Quintic, Stack
from mjdob.signals import (Estimate, NoEstimate, NominalModel, Signals, StackError, col,
                           stack_last)

B = 4


def close(got, want, what=""):
    """Equal to 1e-13 of the compared array's scale (the batch gives the same bits here;
    the tolerance only allows for a libm that differs from numpy's in the last bit)."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, (what, got.shape, want.shape)
    scale = float(np.max(np.abs(want))) if want.size else 0.0
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * max(scale, 1e-300),
                               err_msg=what)


def differs(got, want) -> bool:
    return not np.allclose(np.asarray(got, float), np.asarray(want, float), rtol=1e-9,
                           atol=0.0)


def vary(p, i: int, names):
    """Member i's parameters: each named field scaled by its own factor."""
    return dataclasses.replace(p, **{n: getattr(p, n) * (1.0 + 0.07 * i + 0.013 * j)
                                     for j, n in enumerate(names)})


def estimates(rng, rho: int, k: int = 1, n_x: int | None = None, scale=0.1) -> list:
    return [Estimate(rng.normal(scale=scale, size=rho),
                     tuple(rng.normal(scale=scale, size=rho) for _ in range(k - 1)),
                     None if n_x is None else rng.normal(size=n_x)) for _ in range(B)]


# ---- nominal models ----------------------------------------------------------------------
def hvac_case(rng):
    models = [HVACModel(vary(HVACParams(), i, ("cp", "C1", "C2", "R", "Ro", "Ts", "To")))
              for i in range(B)]
    X = np.column_stack([27 + rng.normal(size=B), 26 + rng.normal(size=B)])
    U = rng.uniform(0.1, 1.0, size=(B, 1))
    return models, X, U, rng.normal(scale=1e-3, size=(B, 1)), rng.normal(scale=1e-5, size=(B, 1))


def amb_case(rng):
    models = [AMBModel(vary(AMBParams(), i, ("s0", "m", "R", "N", "A", "kf"))) for i in range(B)]
    X = np.column_stack([rng.normal(scale=1e-4, size=B), rng.normal(scale=1e-2, size=B),
                         rng.normal(scale=1e-4, size=B), 5e-4 + rng.normal(scale=1e-4, size=B)])
    return (models, X, rng.normal(scale=5.0, size=(B, 2)), rng.normal(scale=0.2, size=(B, 1)),
            rng.normal(scale=1e3, size=(B, 2)))


def ucat_case(rng):
    models = [UCATModel(vary(UCATParams(), i, ("m", "Iz", "a11", "a22", "a33", "Xuu", "Yvv",
                                               "Nrr"))) for i in range(B)]
    return (models, rng.normal(size=(B, 6)), rng.normal(scale=10.0, size=(B, 3)),
            rng.normal(scale=0.1, size=(B, 3)), rng.normal(size=(B, 3)))


CASES = {"hvac": hvac_case, "amb": amb_case, "ucat": ucat_case}


@pytest.mark.parametrize("kind", sorted(CASES))
def test_stacked_nominal_model_gives_each_member_its_own_numbers(kind, rng):
    models, X, U, W, V = CASES[kind](rng)
    batch = type(models[0]).stack(models)
    rho = W.shape[1]
    k = 2 if kind == "amb" else 1
    ests = estimates(rng, rho, k)
    est = Estimate.stack(ests)
    got = {"dynamics": batch.dynamics(X, U, W),
           "flat_input": batch.flat_input(X, V, est)}
    outs = batch.flat_outputs(X, est)
    for b, m in enumerate(models):
        close(got["dynamics"][b], m.dynamics(X[b], U[b], W[b]), "dynamics")
        close(got["flat_input"][b], m.flat_input(X[b], V[b], ests[b]), "flat_input")
        for i, ys in enumerate(m.flat_outputs(X[b], ests[b])):
            close(outs[i][b], ys, f"flat_outputs[{i}]")
        # the one-member model taken back out of the batch is the member again
        close(batch.take(b).dynamics(X[b], U[b], W[b]), m.dynamics(X[b], U[b], W[b]))
        # a single model on the whole batch: row by row
        close(models[0].dynamics(X, U, W)[b], models[0].dynamics(X[b], U[b], W[b]))
    if hasattr(models[0], "flat_rates"):
        rates = batch.flat_rates(X, U, est)
        state = batch.flat_state(outs, est)
        for b, m in enumerate(models):
            close(rates[b], m.flat_rates(X[b], U[b], ests[b]), "flat_rates")
            close(state[b], m.flat_state(m.flat_outputs(X[b], ests[b]), ests[b]), "flat_state")
    if hasattr(models[0], "extended_system"):
        sys_b = batch.extended_system(2)
        g = sys_b.g(X[:, :1], U)
        for b, m in enumerate(models):
            s = m.extended_system(2)
            close(sys_b.A[b], s.A, "A")
            close(g[b], s.g(X[b, :1], U[b]), "g")
    assert np.shape(batch.g2)[-2:] == np.shape(models[0].g2)
    # the members really differ: member 1's numbers are not member 0's
    assert differs(got["dynamics"][1], models[0].dynamics(X[1], U[1], W[1]))


def test_models_of_other_types_or_options_do_not_stack():
    with pytest.raises(StackError, match="other types"):
        HVACModel.stack([HVACModel(HVACParams()), AMBModel(AMBParams())])
    # a truth-side option the nominal model does not use may differ: kept per member
    mixed = AMBModel.stack([AMBModel(AMBParams()), AMBModel(AMBParams(engine="ode"))])
    assert mixed.p.engine.tolist() == ["mujoco", "ode"]
    with pytest.raises(StackError, match="differs in length"):
        UCATModel.stack([UCATModel(UCATParams()), UCATModel(UCATParams(x0=(0.0,) * 5))])

    class Plain(NominalModel):   # not declared batchable
        state = inputs = disturbance = Signals((), ())

        def __init__(self, p):
            self.p = p

        def dynamics(self, x, u, w):
            return x
    with pytest.raises(StackError, match="not batchable"):
        Plain.stack([Plain(HVACParams()), Plain(HVACParams())])


def test_estimate_stack_take_where_and_flat(rng):
    ests = estimates(rng, 3, k=2, n_x=2)
    est = Estimate.stack(ests)
    assert est.w.shape == (B, 3) and est.flat().shape == (B, 6) and est.x.shape == (B, 2)
    for b, e in enumerate(ests):
        close(est.flat()[b], e.flat())
        close(est.take(b).derivatives[0], e.derivatives[0])
    other = Estimate.stack(estimates(rng, 3, k=2, n_x=2))
    mask = np.array([True, False, True, False])
    mixed = est.where(mask, other)
    for b in range(B):
        close(mixed.take(b).flat(), (est if mask[b] else other).take(b).flat())
    none = NoEstimate(np.zeros((B, 3)))
    assert none.flat().shape == (B, 0)
    with pytest.raises(StackError):
        Estimate.stack([ests[0], Estimate(ests[1].w)])   # different number of derivatives


# ---- references --------------------------------------------------------------------------
def test_stacked_references_give_each_member_its_own_derivatives():
    quintics = [Quintic(27.0 - i, 20.0 + 0.5 * i, 3.0 + 2.0 * i) for i in range(B)]
    circles = [Circle(CircleParams(radius=2.0 + 0.3 * i, omega=0.2 + 0.05 * i, phase=0.1 * i,
                                   center=(0.5 * i, -0.2 * i), psi_start=0.1 * i,
                                   psi_end=1.0 + 0.2 * i, psi_duration=2.0 + 3 * i))
               for i in range(B)]
    stacks = [Stack((Constant((0.1 * i,)), Constant((1e-3 * (i + 1), 2.0)))) for i in range(B)]
    for refs in (quintics, circles, stacks):
        batch = type(refs[0]).stack(refs)
        for t in (-1.0, 0.0, 2.5, 4.0, 7.9, 30.0):   # members before, during, after their moves
            for order in (0, 1, 2, 3, 6):
                R = batch.derivatives(t, order)
                for b, r in enumerate(refs):
                    close(R[b], r.derivatives(t, order), f"{type(r).__name__} t={t} {order}")
            close(batch(t)[2], refs[2](t))
        close(batch.take(1).derivatives(2.5, 2), refs[1].derivatives(2.5, 2))
        assert differs(batch.derivatives(2.5, 1)[1], refs[0].derivatives(2.5, 1))
    with pytest.raises(StackError):
        Constant.stack([Constant((1.0,)), Constant((1.0, 2.0))])


# ---- observers ---------------------------------------------------------------------------
def bdo_members():
    models = [AMBModel(vary(AMBParams(), i, ("m", "N", "kf"))) for i in range(B)]
    poles = [(-40.0 * (1 + 0.1 * i), -160.0 * (1 + 0.05 * i)) for i in range(B)]
    x0s = [None, (0.1, -0.2), (0.0, 1.0), (0.3, 0.0)]
    return [BDO(m, p, 2, x0) for m, p, x0 in zip(models, poles, x0s)]


def amb_trajectory(rng, ticks=25):
    X = np.array([1e-4, 0.0, 0.0, 5e-4]) + rng.normal(scale=[1e-5, 1e-3, 1e-5, 1e-5],
                                                       size=(ticks, B, 4))
    return X, rng.normal(scale=3.0, size=(ticks, B, 2))


def test_stacked_bdo_estimates_like_each_member(rng):
    members = bdo_members()
    batch = BDO.stack(members)
    assert batch.L_stack.shape == (B, 2, 4) and batch.g2.shape == (B, 4, 1)
    X, U = amb_trajectory(rng)
    batch.reset(X[0], U[0])
    for b, o in enumerate(members):
        o.reset(X[0, b], U[0, b])
    for k in range(1, len(X)):
        batch.update(X[k], U[k - 1], 1e-4)
        est = batch.estimate()
        for b, o in enumerate(members):
            o.update(X[k, b], U[k - 1, b], 1e-4)
            close(est.flat()[b], o.estimate().flat(), f"tick {k} member {b}")
    assert differs(est.flat()[1], members[0].estimate().flat())
    # a member taken out carries its state on
    one = batch.take(2)
    one.update(X[0, 2], U[0, 2], 1e-4)
    members[2].update(X[0, 2], U[0, 2], 1e-4)
    close(one.estimate().flat(), members[2].estimate().flat())


def per_chain_update(bdo, z, w_hat, x_prev, x, u, dt):
    """Eq. (4) chain by chain, as the observer was first written (independent of the block
    form): z_i += dt (-L_i (F + g2 w0_hat) + w_{i+1}_hat), w_i_hat = z_i + L_i x."""
    L = bdo_gains(bdo.g2, POLES3)
    drift = [bdo.nominal.dynamics(v, u, np.zeros(bdo.rho)) for v in (x_prev, x)]
    innov = 0.5 * (drift[0] + drift[1]) + bdo.g2 @ w_hat[0]
    z_new = []
    for i in range(bdo.k):
        dz = -L[i] @ innov
        if i + 1 < bdo.k:
            dz = dz + w_hat[i + 1]
        z_new.append(z[i] + dt * dz)
    return z_new, [z_new[i] + L[i] @ x for i in range(bdo.k)]


POLES3 = (-3.0, -4.0, -6.0)


def test_block_step_is_the_per_chain_formula(rng):
    """k = 3 on U-CAT (rho = 3): the block-matrix step against eq. (4) chain by chain."""
    model = UCATModel(UCATParams())
    bdo = BDO(model, POLES3, 3, rng.normal(size=9))
    assert bdo.S.shape == (9, 9) and np.array_equal(bdo.S @ np.arange(9.0),
                                                    [3, 4, 5, 6, 7, 8, 0, 0, 0])
    x = rng.normal(size=6)
    bdo.reset(x, np.zeros(3))
    L = bdo_gains(bdo.g2, POLES3)
    w = list(bdo.x0.reshape(3, 3))
    z = [w[i] - L[i] @ x for i in range(3)]
    for _ in range(30):
        x_new, u = x + rng.normal(scale=0.05, size=6), rng.normal(scale=5.0, size=3)
        z, w = per_chain_update(bdo, z, w, x, x_new, u, 0.01)
        bdo.update(x_new, u, 0.01)
        est = bdo.estimate()
        close(est.w, w[0])
        close(est.derivatives[0], w[1])
        close(est.derivatives[1], w[2])
        x = x_new
    # the reference implementation really computes something: a wrong dt is noticed
    z2, w2 = per_chain_update(bdo, z, w, x, x + 0.1, u, 0.02)
    bdo.update(x + 0.1, u, 0.01)
    assert differs(bdo.estimate().w, w2[0])


@dataclass(frozen=True)
class ToyParams:
    gain: float = 1.0


class LinearToy(NominalModel):
    """x1' = x2 + w1, x2' = gain u + w2: the drift is linear and x2 is linear in t over a
    tick with u and w held, so the BDO's trapezoid sees the state increment exactly and its
    error obeys the discrete error system (6) exactly."""

    state = Signals(("x1", "x2"), ("m", "m/s"))
    inputs = Signals(("u",), ("N",))
    disturbance = Signals(("w1", "w2"), ("m/s", "m/s^2"))
    batchable = True

    def __init__(self, p):
        self.p = p
        self.g2 = np.eye(2)

    def dynamics(self, x, u, w):
        return stack_last(col(x, 1) + col(w, 0), self.p.gain * col(u, 0) + col(w, 1))


def exact_toy(x, u, w, T):
    """The toy over T s with u and w held (closed form)."""
    a = u + w[..., 1]
    x1 = x[..., 0] + (x[..., 1] + w[..., 0]) * T + 0.5 * a * T * T
    return np.stack([x1, x[..., 1] + a * T], axis=-1)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_bdo_error_is_the_solution_of_error_system_6(order, rng):
    """Constant w, three members with their own poles and w: the sampled error
    e = (w - w_hat, -w_hat', ...) is exactly (I + T M)^k e(0), M the error matrix of (6),
    and approaches the continuous solution expm(M t) e(0) at first order in T."""
    T, ticks = 0.01, 200
    poles = [tuple(-(2.0 + i) * (1 + 0.5 * j) for j in range(order)) for i in range(3)]
    members = [BDO(LinearToy(ToyParams()), p, order) for p in poles]
    batch = BDO.stack(members)
    w = rng.normal(size=(3, 2))
    x = rng.normal(size=(3, 2))
    batch.reset(x, np.zeros((3, 1)))
    # true (w, w', ...) laid out like Estimate.flat() and the rows of M: chain by chain
    truth = np.concatenate([w, np.zeros((3, 2 * (order - 1)))], axis=1)
    errs = [truth - batch.estimate().flat()]                        # w_hat(0) = 0
    for _ in range(ticks):
        u = rng.normal(size=(3, 1))
        x = exact_toy(x, u[:, 0], w, T)
        batch.update(x, u, T)
        errs.append(truth - batch.estimate().flat())
    errs = np.array(errs)                                           # (ticks+1, 3, 2*order)
    for b, o in enumerate(members):
        M = bdo_error_matrix(list(o.L), o.g2)
        e = errs[:, b]
        Phi = np.eye(2 * order) + T * M
        pred = [e[0]]
        for _ in range(ticks):
            pred.append(Phi @ pred[-1])
        close(e, np.array(pred), f"member {b}: discrete error system")
        cont = np.array([scipy.linalg.expm(M * k * T) @ e[0] for k in range(ticks + 1)])
        assert np.max(np.abs(e - cont)) < 0.1 * np.max(np.abs(cont))     # O(T) apart
    # halving T halves the distance to the continuous solution (first order)
    gaps = [_gap_to_continuous(order, poles[0], w[0], T_) for T_ in (0.01, 0.005)]
    assert 1.6 < gaps[0] / gaps[1] < 2.4


def _gap_to_continuous(order, poles, w, T):
    bdo = BDO(LinearToy(ToyParams()), poles, order)
    M = bdo_error_matrix(list(bdo.L), bdo.g2)
    x = np.zeros(2)
    bdo.reset(x, np.zeros(1))
    e0 = np.concatenate([w, np.zeros(2 * (order - 1))])
    worst = 0.0
    for k in range(1, int(round(1.0 / T)) + 1):
        x = exact_toy(x, 0.0, w, T)
        bdo.update(x, np.zeros(1), T)
        e = e0 - bdo.estimate().flat()
        worst = max(worst, float(np.max(np.abs(e - scipy.linalg.expm(M * k * T) @ e0))))
    return worst


def hvac_esos():
    models = [HVACModel(vary(HVACParams(), i, ("C1", "C2", "R", "Ro", "To"))) for i in range(3)]
    poles = [[-60.0 / 3600 * (1 + 0.2 * i), -70.0 / 3600, -80.0 / 3600] for i in range(3)]
    return [ESO(m.extended_system(1), p, (27.0, 27.0 - i, 0.001 * i))
            for i, (m, p) in enumerate(zip(models, poles))]


def test_stacked_eso_estimates_like_each_member(rng):
    members = hvac_esos()
    members[1]._discretize(0.1)   # one already discretized for this period, one for another
    members[2]._discretize(0.3)
    batch = ESO.stack(members)
    assert batch.L.shape == (3, 3, 1)
    Y = 27.0 + np.cumsum(rng.normal(scale=0.01, size=(40, 3, 1)), axis=0)
    U = rng.uniform(0.0, 1.3, size=(40, 3, 1))
    batch.reset(Y[0], U[0])
    for b, o in enumerate(members):
        o.reset(Y[0, b], U[0, b])
    for k in range(1, len(Y)):
        batch.update(Y[k], U[k - 1], 0.1)
        est = batch.estimate()
        for b, o in enumerate(members):
            o.update(Y[k, b], U[k - 1, b], 0.1)
            close(est.flat()[b], o.estimate().flat(), f"w tick {k}")
            close(est.x[b], o.estimate().x, f"x tick {k}")
    assert differs(est.x[1], members[0].estimate().x)


def test_observers_of_different_structure_do_not_stack():
    with pytest.raises(StackError):
        BDO.stack([BDO(UCATModel(UCATParams()), [-5.0], 1),
                   BDO(UCATModel(UCATParams()), [-5.0, -6.0], 2)])


# ---- controllers -------------------------------------------------------------------------
def test_stacked_feedback_linearization_per_member_gains_and_estimate_use(rng):
    uses = ["continuous", "none", "continuous", "none"]
    models = [UCATModel(vary(UCATParams(), i, ("m", "a11", "Xuu"))) for i in range(B)]
    refs = [Circle(CircleParams(radius=2.0 + 0.2 * i)) for i in range(B)]
    ctrls = [FeedbackLinearization(m, r, [gains_from_poles("p", (-2.0 - i, -2.5))] * 3, use,
                                   lambda y, est: np.asarray(y, float))
             for i, (m, r, use) in enumerate(zip(models, refs, uses))]
    batch = FeedbackLinearization.stack(ctrls)
    X = rng.normal(size=(B, 6))
    ests = estimates(rng, 3)
    for t in (0.0, 1.3, 12.0):
        u = batch.step(t, X, Estimate.stack(ests)).u
        for b, c in enumerate(ctrls):
            close(u[b], c.step(t, X[b], ests[b]).u, f"t={t} member {b}")
    assert differs(u[1], ctrls[0].step(12.0, X[1], ests[1]).u)


def test_hvac_controller_takes_x2_from_the_stacked_eso_estimate(rng):
    models = [HVACModel(vary(HVACParams(), i, ("C2", "R"))) for i in range(3)]
    refs = [Quintic(27.0, 20.0 + i, 36000.0 * (1 + 0.1 * i)) for i in range(3)]
    ctrls = [FeedbackLinearization(m, r, [gains_from_poles("p", (-2 / 3600, -2.5 / 3600))],
                                   use, hvac._state_from)
             for m, r, use in zip(models, refs, ("continuous", "none", "continuous"))]
    batch = FeedbackLinearization.stack(ctrls)
    ests = estimates(rng, 1, n_x=2, scale=1e-3)
    for e in ests:
        e.x[:] = 26.0 + e.x
    Y = 26.0 + rng.normal(size=(3, 1))
    u = batch.step(100.0, Y, Estimate.stack(ests[:3])).u
    for b, c in enumerate(ctrls):
        close(u[b], c.step(100.0, Y[b], ests[b]).u)



def test_hvac_design_gains_per_member_in_a_stacked_controller(rng):
    """HVACFlatness's gain_scale / min_dT stacked as (B,) arrays: each member's input is
    its own, with min_dT active for some members (zone 0.5 ... 1.5 K above Ts) and not
    for others."""
    settings = [(1.0, 0.0), (1.7, 2.0), (0.6, 0.5)]
    models = [HVACModel(vary(HVACParams(), i, ("C2", "R"))) for i in range(3)]
    ref = Quintic(27.0, 20.0, 36000.0)
    ctrls = [HVACFlatness(m, ref, [gains_from_poles("p", (-2 / 3600, -2.5 / 3600))],
                               "continuous", hvac._state_from, k, d)
             for m, (k, d) in zip(models, settings)]
    batch = HVACFlatness.stack(ctrls)
    ests = estimates(rng, 1, n_x=2, scale=1e-3)
    for e in ests:
        e.x[:] = 18.0 + e.x
    Y = np.array([[17.5], [18.0], [18.5]])
    u = batch.step(100.0, Y, Estimate.stack(ests[:3])).u
    for b, c in enumerate(ctrls):
        close(u[b], c.step(100.0, Y[b], ests[b]).u, f"member {b}")
    plain = HVACFlatness(models[1], ref, ctrls[1].gains, "continuous", hvac._state_from)
    assert differs(u[1], plain.step(100.0, Y[1], ests[1]).u)

def amb_guarded(i, use="continuous"):
    p = vary(AMBParams(), i, ("m", "N"))
    inner = FeedbackLinearization(AMBModel(p), Stack((Constant((0.0,)), Constant((1e-3,)))),
                                  [(64000.0 * (1 + 0.1 * i), 4800.0, 120.0), (40.0,)], use,
                                  lambda y, est: y)
    return GuardedFlatness(inner, 3, 1e-6 * (1 + i), "x4", "Wb", "controller (25)")


def test_guard_is_per_member_and_words_each_failure_like_the_single_run(rng):
    ctrls = [amb_guarded(i, use) for i, use in enumerate(("continuous", "none", "continuous"))]
    batch = GuardedFlatness.stack(ctrls)
    X = np.array([1e-4, 0.0, 1e-5, 5e-4]) + rng.normal(scale=1e-6, size=(3, 4))
    ests = estimates(rng, 1, k=2)
    est = Estimate.stack(ests[:3])
    batch.reset(0.0, X, est)
    for b, c in enumerate(ctrls):
        c.reset(0.0, X[b], ests[b])
    u = batch.step(0.001, X, est).u
    for b, c in enumerate(ctrls):
        close(u[b], c.step(0.001, X[b], ests[b]).u)
    Xbad = X.copy()
    Xbad[1, 3] = -2e-6   # member 1 crosses x4 = 0
    with pytest.raises(GuardFailure) as info:
        batch.step(0.002, Xbad, est)
    assert list(info.value.members) == [1]
    with pytest.raises(PlantFailure) as single:
        ctrls[1].step(0.002, Xbad[1], ests[1])
    assert info.value.messages == [str(single.value)]
    # the others go on, unchanged
    rest = batch.take(np.array([0, 2]))
    u = rest.step(0.002, Xbad[[0, 2]], est.take(np.array([0, 2]))).u
    close(u[1], ctrls[2].step(0.002, Xbad[2], ests[2]).u)


def event_members():
    uses = ("continuous", "events", "none", "events")
    models = [UCATModel(vary(UCATParams(), i, ("m", "a11", "a22", "Nrr"))) for i in range(B)]
    refs = [Circle(CircleParams(radius=2.0 + 0.1 * i, omega=0.2 + 0.02 * i,
                                psi_duration=10.0 - i)) for i in range(B)]
    return [EventFlatness(m, r, (2.0 + 0.1 * i, 2.0, 1.5 + 0.2 * i), 0.05 + 0.01 * i, use)
            for i, (m, r, use) in enumerate(zip(models, refs, uses))]


def test_stacked_event_controller_follows_each_member(rng):
    ctrls = event_members()
    batch = EventFlatness.stack(ctrls)
    x0 = np.array([-4.0, 0.0, 4.0, 0.0, 0.0, 0.0])
    X = x0 + rng.normal(scale=0.01, size=(B, 6))
    ests = estimates(rng, 3)
    batch.reset(0.0, X, Estimate.stack(ests))
    for b, c in enumerate(ctrls):
        c.reset(0.0, X[b], ests[b])
    n_events = np.zeros(B, int)
    for k in range(1, 60):
        t = 0.05 * k
        X = X + rng.normal(scale=0.015, size=(B, 6))       # drifting: events now and then
        ests = estimates(rng, 3)
        out = batch.step(t, X, Estimate.stack(ests))
        for b, c in enumerate(ctrls):
            single = c.step(t, X[b], ests[b])
            assert out.event[b] == single.event, (k, b)
            close(out.u[b], single.u, f"u tick {k} member {b}")
            close(batch.deviation[b], c.deviation)
        n_events += out.event
    assert n_events.min() > 0 and len(set(n_events)) > 1     # per member, not all alike
    plans = batch.planned(3.1, 1)
    for b, c in enumerate(ctrls):
        for i in range(3):
            close(plans[i][b], c.planned(3.1, 1)[i])


def test_one_member_replans_while_the_others_do_not(rng):
    ctrls = event_members()
    batch = EventFlatness.stack(ctrls)
    x0 = np.array([-4.0, 0.0, 4.0, 0.0, 0.0, 0.0])
    X = np.tile(x0, (B, 1))
    est0 = Estimate.stack(estimates(rng, 3))
    batch.reset(0.0, X, est0)
    batch.step(0.01, X, est0)
    before = (batch.coeffs.copy(), batch.t_e.copy(), batch.latched.w.copy())
    X2 = X.copy()
    X2[3] += [0.4, 0.1, -0.3, 0.0, 0.1, 0.0]     # member 3 (estimate use: events) is pushed off
    est1 = Estimate.stack(estimates(rng, 3))
    out = batch.step(0.02, X2, est1)
    assert out.event.tolist() == [False, False, False, True]
    assert batch.t_e.tolist() == [0.0, 0.0, 0.0, 0.02]
    assert np.array_equal(batch.coeffs[:3], before[0][:3])
    assert not np.array_equal(batch.coeffs[3], before[0][3])
    # member 3 latched the estimate of its event; member 1 (also 'events') kept its own
    assert np.array_equal(batch.latched.w[3], est1.w[3])
    assert np.array_equal(batch.latched.w[1], before[2][1])
    # and the replanned member is the single controller replanning
    single = ctrls[3]
    single.reset(0.0, X[3], est0.take(3))
    single.step(0.01, X[3], est0.take(3))
    s_out = single.step(0.02, X2[3], est1.take(3))
    assert s_out.event
    close(out.u[3], s_out.u)
    close(batch.coeffs[3], single.coeffs)


def test_vectorized_plans_are_fit_plan_and_plan_derivatives(rng):
    K = np.array([2.0, 1.3, 0.7])
    E = rng.normal(size=(3, 4))
    powK = neg_powers(K, 6)
    a = fit_plans(E, powK)
    for i in range(3):
        assert np.array_equal(a[i], fit_plan(E[i], K[i]))
    dc = derivative_table(a, 6)
    P = plan_values(dc, K, powK, 0.37, 6)
    for i in range(3):
        assert np.array_equal(P[i], plan_derivatives(a[i], K[i], 0.37, 6))


def test_controllers_of_different_structure_do_not_stack():
    ctrls = event_members()
    flat = FeedbackLinearization(ctrls[0].nominal, ctrls[0].reference,
                                 [(1.0, 2.0)] * 3, "none", lambda y, est: y)
    with pytest.raises(StackError):
        EventFlatness.stack([ctrls[0], flat])
    other = FeedbackLinearization(ctrls[0].nominal, ctrls[0].reference,
                                  [(1.0, 2.0)] * 3, "none", lambda y, est: 2 * y)
    with pytest.raises(StackError, match="state_from"):
        FeedbackLinearization.stack([flat, other])


class TwoOrders(NominalModel):
    """x1'' = u1 + w1, x2' = u2 + w2: flat outputs of relative degrees 2 and 1, so the
    event controller pads the second output's plan."""

    state = Signals(("x1", "v1", "x2"), ("m", "m/s", "m"))
    inputs = Signals(("u1", "u2"), ("m/s^2", "m/s"))
    disturbance = Signals(("w1", "w2"), ("m/s^2", "m/s"))
    flat_orders = (2, 1)
    batchable = True

    def __init__(self, p):
        self.p = p

    def dynamics(self, x, u, w):
        return stack_last(col(x, 1), col(u, 0) + col(w, 0), col(u, 1) + col(w, 1))

    def flat_outputs(self, x, est):
        return [stack_last(col(x, 0), col(x, 1)), stack_last(col(x, 2))]

    def flat_state(self, ys, est):
        return stack_last(col(ys[0], 0), col(ys[0], 1), col(ys[1], 0))

    def flat_input(self, x, v, est):
        return stack_last(col(v, 0) - col(est.w, 0), col(v, 1) - col(est.w, 1))

    def flat_rates(self, x, u, est):
        return stack_last(col(u, 0) + col(est.w, 0), col(u, 1) + col(est.w, 1))


def test_event_plans_of_outputs_of_different_degree_are_the_per_output_formulas(rng):
    ref = Constant((0.5, -0.3))
    members = [EventFlatness(TwoOrders(ToyParams()), ref, (2.0 + i, 1.0 + 0.5 * i), 0.01,
                             use) for i, use in enumerate(("continuous", "none", "events"))]
    batch = EventFlatness.stack(members)
    X0 = rng.normal(size=(3, 3))
    ests = estimates(rng, 2)[:3]
    batch.reset(0.0, X0, Estimate.stack(ests))
    X1 = X0 + rng.normal(scale=0.5, size=(3, 3))
    out = batch.step(0.1, X1, Estimate.stack(ests))
    assert out.event.all()
    assert np.all(batch.coeffs[:, 1, 2] == 0.0)          # degree 1: no s^2 term
    for b, c in enumerate(members):
        c.reset(0.0, X0[b], ests[b])
        single = c.step(0.1, X1[b], ests[b])
        close(out.u[b], single.u)
        # independently: the refit at the event (t_e = 0.1) starts from the input held
        # before it (zero, at rest) and the estimate in use ('events' latches this one)
        w = Estimate(np.zeros(2)) if c.use == "none" else ests[b]
        model = TwoOrders(ToyParams())
        top = model.flat_rates(X1[b], np.zeros(2), w)
        ys = model.flat_outputs(X1[b], w)
        R = ref.derivatives(0.1, 2)
        for i, r in enumerate((2, 1)):
            e = np.append(ys[i][:r], top[i]) - R[:r + 1, i]
            a = fit_plan(e, c.K[i])
            close(c.coeffs[i, :r + 1], a)
            for k in (0, 1, 3):
                want = plan_derivatives(a, c.K[i], 0.15 - 0.1, k) + ref.derivatives(0.15, k)[:, i]
                close(c.planned(0.15, k)[i], want)
                close(batch.planned(0.15, k)[i][b], want)
