"""Compiled closed loop of the U-CAT underwater robot (paper Sec. 4.3): MuJoCo plant with
the eq. (28) hydrodynamics, generalized BDO (4) of any order (or no observer), the
event-based flatness controller (19)-(20) in all three estimate uses or feedback
linearization (18), circle reference for (X, Y) and a quintic for psi.

Every member of a group has its own MjModel/MjData (``parts[b].plant``; the rigid-body
mass differs with the mismatch) and its own numbers (true and nominal parameters, BDO
gains, K, eps, poles, reference, estimate use); the kernel repeats the generic loop of
:mod:`mjdob.sim` tick for tick with the same operations in the same order as the Python
classes, so the two agree to rounding: bit for bit for feedback linearization; the event
controller's plan (19) takes ``np.exp``, whose SIMD loop (AVX-512) may differ from
``math.exp`` in the last bit, and numpy's ``@``, ``dot`` and ``norm`` go through BLAS, whose
summation order may differ too. MuJoCo's ``mj_step`` is called from compiled code on the
member's own MjData, whose buffers the kernel views in place, so after a run each plant's
MjData holds the final state as after the generic loop.

Per tick k of a member (t_k = k T)::

    y_k = x(t_k) + noise                      x = (X, u, Y, v, psi, r) from qpos, qvel
    k = 0: BDO reset          k > 0: BDO step (4) with u_{k-1}          (or w_hat = 0)
    k = 0: controller reset (first plan, eq. (20))
    u_cmd = event-based (19)-(20) or feedback linearization (18); finite check; clip
    check the state (sim._check_state); record row k
    substeps: hydrodynamics (28) from start-of-step forces -> ctrl, xfrc, qfrc; mj_step
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ..observers.compiled import CompiledObserver
from .. import drift
from ..plants import ucat_flow
from .. import reference_tick
from . import base, mjconst, observe, perturb, user
from .ticks import condition_command as _condition, pose_rows as _pose_rows
from .base import NOT_FINITE_INPUT, NOT_FINITE_STATE, OK, PLANT_FAILURE, STATE_BOUND
from .jitcache import jit

_call2 = base.call2()
_call5, _call10 = base.call_ptrs(5), base.call_ptrs(10)
_as_ptr = base.as_ptr()
_delay_bias, _sample = perturb.sensor_delay_bias, perturb.sensor_sample
_store, _wants, _command = perturb.sensor_store, perturb.sensor_wants, perturb.actuator_command
_drift_values = perturb.drift_values
_current_velocity = jit(ucat_flow.current_velocity)
_flow_wrench = jit(ucat_flow.flow_wrench)
#: the true parameters drift can change in the kernel; m and Iz live in the MuJoCo model
#: too (the member's own copy, then mj_setConst, as UCATPlant.set_true_params does)
DRIFT_FIELDS = ("m", "Iz", "a11", "a22", "a33", "Xuu", "Yvv", "Nrr")


# ---- packed per-member numbers: column indices ----------------------------------------
# eq. (28) parameters (true ones for the plant, nominal ones for observer and controller)
H_M11, H_M22, H_M33, H_XUU, H_YVV, H_NRR, H_M, H_IZ = range(8)
N_HYDRO = 8
R_ORDER = 2          # rows r, r', r'' (every flat output has relative degree 2)
# estimate use (controllers.base.ESTIMATE_USES) and controller kinds
USE_NONE, USE_CONTINUOUS, USE_EVENTS = 0, 1, 2
USES = {"none": USE_NONE, "continuous": USE_CONTINUOUS, "events": USE_EVENTS}
CTRL_EVENT, CTRL_FLATNESS = 0, 1
# plant failures inside the physics steps (UCATPlant.step)
FAIL_ACCEL, FAIL_VELOCITY = 1, 2


# ---- eq. (28): body-frame accelerations --------------------------------------------------
@jit
def body_accel(H, u, v, r, tau1, tau2, tau3):
    """(u', v', r') of eq. (28) for total body-frame forces tau (plants.ucat.body_accel)."""
    m11, m22, m33 = H[H_M11], H[H_M22], H[H_M33]
    du = (m22 * v * r - H[H_XUU] * u * abs(u) + tau1) / m11
    dv = (-m11 * u * r - H[H_YVV] * v * abs(v) + tau2) / m22
    dr = (-(m22 - m11) * u * v - H[H_NRR] * r * abs(r) + tau3) / m33
    return du, dv, dr


# ---- plant: MuJoCo rigid body + eq. (28) hydrodynamics through qfrc_applied --------------
@jit
def ucat_state(qpos, qvel, x):
    """x = (X, u, Y, v, psi, r) from the planar joints (UCATPlant.state)."""
    Xd, Yd, r = qvel[0], qvel[1], qvel[2]
    psi = qpos[2]
    c, s = math.cos(psi), math.sin(psi)
    x[0], x[1], x[2] = qpos[0], c * Xd + s * Yd, qpos[1]
    x[3], x[4], x[5] = -s * Xd + c * Yd, psi, r


@jit
def plant_step(H, G, body, qpos, qvel, ctrl, qfrc, xfrc, u, F0, F1, F2, mj_step, m_addr,
               d_addr):
    """One physics step of UCATPlant.step: the eq. (28) joint accelerations from the forces
    at the start of the step (thrust G u, world wrench F = (F0, F1, F2), damping,
    Coriolis/Munk), written as ctrl, xfrc_applied (wrench at the hull) and qfrc_applied,
    then mj_step. Returns 0, FAIL_ACCEL (nothing written) or FAIL_VELOCITY (after it)."""
    Xd, Yd, r = qvel[0], qvel[1], qvel[2]
    psi = qpos[2]
    c, s = math.cos(psi), math.sin(psi)
    uu, vv = c * Xd + s * Yd, -s * Xd + c * Yd
    t1 = G[0, 0] * u[0] + G[0, 1] * u[1] + G[0, 2] * u[2]     # body-frame thrust B u
    t2 = G[1, 0] * u[0] + G[1, 1] * u[1] + G[1, 2] * u[2]
    t3 = G[2, 0] * u[0] + G[2, 1] * u[1] + G[2, 2] * u[2]
    du, dv, dr = body_accel(H, uu, vv, r, t1 + c * F0 + s * F1, t2 - s * F0 + c * F1,
                            t3 + F2)
    ax, ay, ar = c * du - s * dv - r * Yd, s * du + c * dv + r * Xd, dr
    if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(ar)):
        return FAIL_ACCEL
    ctrl[0], ctrl[1], ctrl[2] = u[0], u[1], u[2]
    o = 6 * body
    xfrc[o], xfrc[o + 1], xfrc[o + 2] = F0, F1, 0.0
    xfrc[o + 3], xfrc[o + 4], xfrc[o + 5] = 0.0, 0.0, F2
    # what MuJoCo adds itself (actuators, xfrc_applied) is removed from M_RB qdd
    qfrc[0] = H[H_M] * ax - (c * t1 - s * t2) - F0
    qfrc[1] = H[H_M] * ay - (s * t1 + c * t2) - F1
    qfrc[2] = H[H_IZ] * ar - t3 - F2
    _call2(mj_step, m_addr, d_addr)
    if abs(qvel[0]) + abs(qvel[1]) > 1e3 or abs(qvel[2]) > 1e4:
        return FAIL_VELOCITY
    return 0


@jit
def add_current(CUR, n_cur, H, qpos, qvel, row):
    """The water currents' wrench at the state now (DisturbanceSignals.add_state), added
    to one physics step's disturbance row; CUR rows: speed, direction, centre X and Y,
    width (0: uniform), in the scenario's order."""
    for i in range(n_cur):
        vx, vy = _current_velocity(CUR[i, 0], CUR[i, 1], CUR[i, 2], CUR[i, 3], CUR[i, 4],
                                   qpos[0], qpos[1])
        f0, f1, f2 = _flow_wrench(H[H_XUU], H[H_YVV], qpos[2], qvel[0], qvel[1], vx, vy)
        row[0] += f0
        row[1] += f1
        row[2] += f2


@jit
def drift_step(DR, target, b, t, pv, rel, vals, H, rb, set_const, model, mi):
    """Member b's drifting true parameters at time t (drift.drift_values) into its
    parameter vector ``pv`` (DRIFT_FIELDS order) and its eq. (28) row ``H`` (the sums
    m11 = m + a11, m22 = m + a22, m33 = Iz + a33 as UCATParams computes them). A new m or
    Iz also goes into the member's own MuJoCo model (``rb``: its kernels/mjconst row;
    ``mi``: scratch of 2), as UCATPlant.set_true_params does."""
    _drift_values(DR.param[b], DR.shape[b], DR.start[b], DR.amount[b], DR.duration[b],
                  DR.period[b], DR.base[b], t, rel, vals)
    m_old, iz_old = pv[0], pv[1]
    for i in range(vals.shape[0]):
        if target[b, i] >= 0:
            pv[target[b, i]] = vals[i]
    if pv[0] != m_old or pv[1] != iz_old:
        mi[0], mi[1] = pv[0], pv[1]
        mjconst.write_and_refresh(rb, mi, set_const, model)
    H[H_M11], H[H_M22], H[H_M33] = pv[0] + pv[2], pv[0] + pv[3], pv[1] + pv[4]
    H[H_XUU], H[H_YVV], H[H_NRR] = pv[5], pv[6], pv[7]
    H[H_M], H[H_IZ] = pv[0], pv[1]


@jit
def nominal_disturbance(H, psi, F, w):
    """The wrench F as eq. (28)'s w: body-frame force over the true m11, m22, moment over
    the true m33 (UCATPlant.nominal_disturbance)."""
    c, s = math.cos(psi), math.sin(psi)
    w[0] = (c * F[0] + s * F[1]) / H[H_M11]
    w[1] = (-s * F[0] + c * F[1]) / H[H_M22]
    w[2] = F[2] / H[H_M33]


# ---- observer: generalized BDO, eq. (4), nominal drift of eq. (28) ------------------------
@jit
def nominal_drift(H, x, u, f):
    """f = UCATModel.dynamics(x, u, 0): eq. (28) with nominal parameters and w = 0."""
    uu, v, psi, r = x[1], x[3], x[4], x[5]
    c, s = math.cos(psi), math.sin(psi)
    du, dv, dr = body_accel(H, uu, v, r, u[0], u[1], u[2])
    f[0], f[1], f[2] = c * uu - s * v, du + 0.0, s * uu + c * v
    f[3], f[4], f[5] = dv + 0.0, r, dr + 0.0


# ---- flatness maps of U-CAT, relations (16)/(17), nominal parameters --------------------
@jit
def flat_rates(H, x, u, w):
    """(X'', Y'', psi'') that input u produces at state x with estimate w
    (UCATModel.flat_rates, the inverse of flat_input)."""
    uu, vv, psi, r = x[1], x[3], x[4], x[5]
    c, s = math.cos(psi), math.sin(psi)
    du, dv, dr = body_accel(H, uu, vv, r, u[0], u[1], u[2])
    du, dv, dr = du + w[0], dv + w[1], dr + w[2]
    return (c * du - s * dv - r * (s * uu + c * vv),
            s * du + c * dv + r * (c * uu - s * vv), dr)


@jit
def flat_input(H, X, uu, Y, vv, psi, r, v0, v1, v2, w, u):
    """phi_u, eq. (14)/(17): the input giving (X'', Y'', psi'') = v at state
    (X, u, Y, v, psi, r) with estimate w (UCATModel.flat_input)."""
    c, s = math.cos(psi), math.sin(psi)
    du = c * v0 + s * v1 + r * vv
    dv = -s * v0 + c * v1 - r * uu
    dr = v2
    m11, m22, m33 = H[H_M11], H[H_M22], H[H_M33]
    u[0] = m11 * (du - w[0]) - m22 * vv * r + H[H_XUU] * uu * abs(uu)
    u[1] = m22 * (dv - w[1]) + m11 * uu * r + H[H_YVV] * vv * abs(vv)
    u[2] = m33 * (dr - w[2]) + (m22 - m11) * uu * vv + H[H_NRR] * r * abs(r)


# ---- event-based flatness control, eqs. (19)-(20) ---------------------------------------
@jit
def fit_plan(e, powK, i, comb, fact, dp, coeffs):
    """Eq. (20) for flat output i: coefficients a_j = coeffs[i, j] of p with
    (p e^{-K s})^(j)(0) = e[j] (event.fit_plan); powK[i, n] = (-K_i)^n, comb[j, l] =
    C(j, l), fact[j] = j!."""
    r = e.shape[0] - 1
    for j in range(r + 1):
        acc = 0.0
        for l in range(j):
            acc += comb[j, l] * dp[l] * powK[i, j - l]
        dp[j] = e[j] - acc
    for j in range(r + 1):
        coeffs[i, j] = dp[j] / fact[j]


@jit
def plan_derivatives(coeffs, i, K, powK, comb, fact, s, order, dp, out):
    """Eq. (19) without r(t) for flat output i: (p e^{-K s})^(j) at s for j = 0..order
    (event.plan_derivatives; p's derivatives as references.polynomial_derivatives)."""
    n = coeffs.shape[1]
    for m in range(order + 1):
        acc = 0.0
        for j in range(n - 1, m - 1, -1):
            acc = acc * s + coeffs[i, j] * fact[j] / fact[j - m]
        dp[m] = acc
    ex = math.exp(-K[i] * s)
    for j in range(order + 1):
        acc = 0.0
        for l in range(j + 1):
            acc += comb[j, l] * dp[l] * powK[i, j - l]
        out[j] = acc * ex


@jit
def event_replan(H, K, powK, comb, fact, R, t, x, u_prev, w, coeffs, t_e, e, dp):
    """Eq. (20): each plan starts at the measured flat outputs (X, X'), (Y, Y'), (psi, r)
    (relations (16)) and at the second derivatives that the previous input gives."""
    psi, r = x[4], x[5]
    c, s = math.cos(psi), math.sin(psi)
    ys1 = (c * x[1] - s * x[3], s * x[1] + c * x[3], r)
    top = flat_rates(H, x, u_prev, w)
    for i in range(3):
        e[0] = x[2 * i] - R[0, i]
        e[1] = ys1[i] - R[1, i]
        e[2] = top[i] - R[2, i]
        fit_plan(e, powK, i, comb, fact, dp, coeffs)
    t_e[0] = t


@jit
def event_step(H, Kd, K, powK, comb, fact, eps, dwell, use, R, t, x, w_obs, u_prev, latched,
               coeffs, t_e, wz, pd, yr, e, dp, u, pdev, limit, ulim, PR, b, L):
    """EventFlatness.step: planned outputs (19), the event test ||(X, Y, psi) - planned||
    > eps (and, with a minimum dwell, t - t_e >= dwell), the replan (20) at an event
    (latching the estimate in use 'events'), then
    u = phi_u(y_r, y_r', y_r'', w) with phi_x from the plan. Returns the event flag;
    ``pdev`` gets the planned outputs compared with (0..2) and the deviation norm (3).
    ``K``, ``powK``: the plan in force's decay rates; ``Kd`` the design's (:func:`replan`)."""
    dev = 0.0
    for i in range(3):
        plan_derivatives(coeffs, i, K, powK, comb, fact, t - t_e[0], 0, dp, pd)
        pdev[i] = pd[0] + R[0, i]
        d = x[2 * i] - pdev[i]
        dev += d * d
    pdev[3] = math.sqrt(dev)
    event = pdev[3] > eps
    if dwell > 0:      # EventFlatness.step's guard against Zeno behaviour
        event = event and t - t_e[0] >= dwell - 1e-9
    if event:
        if use == USE_EVENTS:
            for a in range(3):
                latched[a] = w_obs[a]
        replan(H, Kd, K, powK, comb, fact, R, t, x, u_prev,
               estimate_in_use(use, w_obs, latched, wz), coeffs, t_e, e, dp, limit, ulim, PR,
               b, L)
    w = estimate_in_use(use, w_obs, latched, wz)
    plan_input(H, K, powK, comb, fact, coeffs, t - t_e[0], R, w, pd, dp, yr, u)
    for a in range(3):
        u_prev[a] = u[a]
    return event


@jit
def plan_input(H, K, powK, comb, fact, coeffs, s, R, w, pd, dp, yr, u):
    """EventFlatness._input: u = phi_u(y_r, y_r', y_r'', w) of the plan (19) at s = t - t_e
    with the reference's rows R at t; phi_x, relations (13)/(16), from the planned
    (X, X'), (Y, Y'), (psi, psi')."""
    for i in range(3):
        plan_derivatives(coeffs, i, K, powK, comb, fact, s, 2, dp, pd)
        for j in range(3):
            yr[i, j] = pd[j] + R[j, i]
    psi, r = yr[2, 0], yr[2, 1]
    c, sn = math.cos(psi), math.sin(psi)
    dX, dY = yr[0, 1], yr[1, 1]
    flat_input(H, yr[0, 0], c * dX + sn * dY, yr[1, 0], -sn * dX + c * dY, psi, r,
               yr[0, 2], yr[1, 2], yr[2, 2], w, u)


class LimitScratch(NamedTuple):
    """Scratch of one limited replan (:func:`replan`): the trial decay rates (3,), their
    powers (3, 3), the trial plan (3, 3), the reference's rows (3, 3) and the plan's values
    (3), (3), (3, 3) and nominal input (3) at a checked point."""

    K: np.ndarray
    powK: np.ndarray
    coeffs: np.ndarray
    R: np.ndarray
    pd: np.ndarray
    dp: np.ndarray
    yr: np.ndarray
    u: np.ndarray


#: EventFlatness.SLOWER and CHECKS: the slower decays a limited replan may take, and the
#: samples of its nominal input checked against u_limit over 4 / K s
SLOWER = (1.0, 0.5, 0.25, 0.125)
CHECKS = 16


@jit
def replan(H, Kd, K, powK, comb, fact, R, t, x, u_prev, w, coeffs, t_e, e, dp, limit, ulim,
           PR, b, L):
    """EventFlatness._replan: eq. (20) with the design's decay rates ``Kd``; with
    ``limit`` (limited replans, issue 20), the fastest of ``Kd * SLOWER`` whose planned
    nominal input (14) stays within |u_i| <= ulim_i at CHECKS points over 4 / K s (the
    slowest where none does). The plan in force goes to ``coeffs``, ``K``, ``powK``;
    ``L``: the LimitScratch."""
    if not limit:
        event_replan(H, K, powK, comb, fact, R, t, x, u_prev, w, coeffs, t_e, e, dp)
        return
    for si in range(len(SLOWER)):
        Ks, Ps = L.K, L.powK
        for i in range(3):   # (-K)^m as event.neg_powers computes it
            Ks[i] = Kd[i] * SLOWER[si]
            Ps[i, 0], Ps[i, 1], Ps[i, 2] = 1.0, -Ks[i], Ks[i] * Ks[i]
        event_replan(H, Ks, Ps, comb, fact, R, t, x, u_prev, w, L.coeffs, t_e, e, dp)
        stop = 4.0 / min(Ks[0], min(Ks[1], Ks[2]))
        step = stop / (CHECKS - 1)       # np.linspace's points
        worst = 0.0
        for n in range(CHECKS):
            tt = t + (n * step + 0.0 if n < CHECKS - 1 else stop)
            _pose_rows(PR, b, tt, L.R)
            plan_input(H, Ks, Ps, comb, fact, L.coeffs, tt - t, L.R, w, L.pd, L.dp, L.yr,
                       L.u)
            for a in range(3):
                v = abs(L.u[a]) / ulim[a]
                if v > worst or v != v:  # np.maximum: a NaN stays
                    worst = v
        if worst <= 1.0 or si == len(SLOWER) - 1:
            for i in range(3):
                K[i] = Ks[i]
                for j in range(3):
                    powK[i, j] = Ps[i, j]
                    coeffs[i, j] = L.coeffs[i, j]
            return


@jit
def estimate_in_use(use, w_obs, latched, wz):
    """EventFlatness._estimate: zeros ('none'), the latched estimate ('events') or the
    latest one ('continuous')."""
    if use == USE_NONE:
        return wz
    if use == USE_EVENTS:
        return latched
    return w_obs


# ---- feedback linearization, eq. (18) ----------------------------------------------------
@jit
def flatness_step(H, q, use, R, x, w_obs, wz, u):
    """FeedbackLinearization.step: v_i = r_i'' - q_i0 (y_i - r_i) - q_i1 (y_i' - r_i') on
    (X, Y, psi) with (16), then u = phi_u(x, v, w)."""
    w = w_obs if use == USE_CONTINUOUS else wz
    psi, r = x[4], x[5]
    c, s = math.cos(psi), math.sin(psi)
    ys1 = (c * x[1] - s * x[3], s * x[1] + c * x[3], r)
    v0 = R[2, 0] - (q[0, 0] * (x[0] - R[0, 0]) + q[0, 1] * (ys1[0] - R[1, 0]))
    v1 = R[2, 1] - (q[1, 0] * (x[2] - R[0, 1]) + q[1, 1] * (ys1[1] - R[1, 1]))
    v2 = R[2, 2] - (q[2, 0] * (x[4] - R[0, 2]) + q[2, 1] * (ys1[2] - R[1, 2]))
    flat_input(H, x[0], x[1], x[2], x[3], x[4], x[5], v0, v1, v2, w, u)


# ---- a user's compiled observer (observers/compiled, kernels/user) ---------------------
@jit
def user_tick(addr, P, S, X, Hn, T, k, y, u, x_prev, w_hat, f0, fm, f1, xm, cu):
    """CompiledObserver.reset / update through its C wrappers at ``addr`` (start, step):
    the nominal drift at the last and the new measurement and at their midpoint."""
    if k == 0:
        _call5(addr[0], P.ctypes.data, S.ctypes.data, y.ctypes.data, w_hat.ctypes.data,
               X.ctypes.data)
    else:
        nominal_drift(Hn, x_prev, u, f0)
        for i in range(x_prev.shape[0]):
            xm[i] = 0.5 * (x_prev[i] + y[i])
        nominal_drift(Hn, xm, u, fm)
        nominal_drift(Hn, y, u, f1)
        cu[0] = T
        for a in range(u.shape[0]):
            cu[1 + a] = u[a]
        _call10(addr[1], P.ctypes.data, S.ctypes.data, cu.ctypes.data, x_prev.ctypes.data,
                y.ctypes.data, f0.ctypes.data, fm.ctypes.data, f1.ctypes.data,
                w_hat.ctypes.data, X.ctypes.data)
    for i in range(y.shape[0]):
        x_prev[i] = y[i]


# ---- the loop over members and ticks ---------------------------------------------------
@jit
def run_members(lo, hi, k0, k1, n_ticks, T, sub, D, Nz, row_of, next_row, ctrl_kind, has_obs,
                mj_step, m_addr, d_addr, buf, body, HP, G, HN, bound, u_lo, u_hi,
                O, PR, Kd, K, powK, comb, fact, eps, dwell, use, q,
                z, w_hat, x_prev, u_app, u_prev, latched, coeffs, t_e, n_phys,
                status, ticks, fail_kind, fail_t, fail_v,
                r_t, r_x, r_y, r_u, r_sat, r_w, r_what, r_z, r_yref, r_event, r_plan, r_dev,
                has_sens, S, SD, has_act, A, r_ucmd, has_drift, DR, target, PV, r_theta,
                has_cur, CUR, n_cur, user_obs, UP, US, UX, UA, r_xhat, RB, set_const,
                limit, ulim, cond, CU, CD, crate):
    """Ticks k0 <= k < k1 of members lo <= b < hi that are still running (sim.run_loop).

    buf[b] holds the addresses of member b's qpos, qvel, ctrl, qfrc_applied, xfrc_applied
    and its number of bodies. ``S``, ``A``: the members' SensorArrays and ActuatorArrays
    (mjdob/sensors, actuators), ``SD`` the sensor's uniforms of the chunk's ticks; ``DR``
    the drift schedules (mjdob/drift), ``target`` where each drifting parameter goes in
    ``PV``, the members' true parameters in DRIFT_FIELDS order; ``CUR`` (B, terms, 5) the
    water currents (``n_cur[b]`` of them), added into ``D`` in place before each step;
    ``user_obs``: the members' observers are compiled user observers (kernels/user: params
    ``UP``, states ``US``, state estimates ``UX``, start / step addresses ``UA``). ``PR``:
    the references (reference_tick.PoseReference); ``Kd`` the design's decay rates, ``K``,
    ``powK`` the plan in force's; ``limit``, ``ulim``: limited replans and their nominal
    limits; ``cond``, ``CU``, ``CD``, ``crate``: observer conditioning and its nominal
    range, rate and whether any rate is finite (controllers/conditioning_tick)."""
    n, rho = 6, 3
    k_obs = O.L.shape[1]
    x = np.empty(n)
    y = np.empty(n)
    u_cmd = np.empty(3)
    u = np.empty(3)
    w = np.empty(3)
    wz = np.zeros(3)
    R = np.empty((R_ORDER + 1, 3))
    f0, f1, s_n, s_rho = np.empty(n), np.empty(n), np.empty(n), np.empty(rho)
    fm, xm, cu, mi = np.empty(n), np.empty(n), np.empty(4), np.empty(2)
    s_k = np.empty((k_obs, rho))
    pd, e, dp = np.empty(3), np.empty(3), np.empty(3)
    yr = np.empty((3, 3))
    pdev = np.empty(4)
    xs = np.empty(n)
    rel, vals = np.empty(DR.base.shape[1]), np.empty(DR.base.shape[1])
    L = LimitScratch(np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)),
                     np.empty(3), np.empty(3), np.empty((3, 3)), np.empty(3))
    c_prev = np.empty(3)
    for b in range(lo, hi):
        if status[b] != OK:
            continue
        qpos = numba.carray(_as_ptr(buf[b, 0]), 3)
        qvel = numba.carray(_as_ptr(buf[b, 1]), 3)
        ctrl = numba.carray(_as_ptr(buf[b, 2]), 3)
        qfrc = numba.carray(_as_ptr(buf[b, 3]), 3)
        xfrc = numba.carray(_as_ptr(buf[b, 4]), 6 * buf[b, 5])
        # this member's numbers and state (views, taken once per chunk)
        Hp, Hn, Gb, Db, Nb = HP[b], HN[b], G[b], D[b], Nz[b]
        zb, whb, xpb = z[b], w_hat[b], x_prev[b]
        Kb, powKb, qb, cb, teb = K[b], powK[b], q[b], coeffs[b], t_e[b:b + 1]
        ub, upb, latb = u_app[b], u_prev[b], latched[b]
        useb, epsb, bodyb, mb, db = use[b], eps[b], body[b], m_addr[b], d_addr[b]
        lo_b, hi_b, bound_b = u_lo[b], u_hi[b], bound[b]
        w_obs = whb[0] if has_obs else wz
        s_buf, s_want, s_flags, s_last = S.buf[b], S.want[b], S.flags[b], S.last[b]
        a_r, a_app, a_sat, a_hist = A.r[b], A.applied[b], A.saturated[b], A.hist[b]
        for k in range(k0, k1):
            j = k - k0
            t = k * T
            ucat_state(qpos, qvel, x)                    # measure the full state
            if has_sens:                                 # delay, bias; noise; the rest
                _delay_bias(S.steps[b], s_buf, S.bias[b], s_flags, k * sub, x, y)
                for i in range(n):
                    y[i] = y[i] + Nb[j, i]
                _sample(S.outlier_prob[b], S.outlier_size[b], S.quantum[b], S.dropout[b],
                        s_flags, s_last, SD[b, j], k, y)
            else:
                for i in range(n):
                    y[i] = x[i] + Nb[j, i]               # sensor noise
            if has_obs and user_obs:                     # a user's compiled observer
                user_tick(UA[b], UP[b], US[b], UX[b], Hn, T, k, y, ub, xpb, whb, f0, fm, f1,
                          xm, cu)
            elif has_obs:                                # BDO (4): reset / update
                if k == 0:
                    observe.bdo_start(O.L[b], O.w0[b], y, zb, whb, xpb)
                else:                                    # nominal drift at both ends
                    nominal_drift(Hn, xpb, ub, f0)
                    nominal_drift(Hn, y, ub, f1)
                    observe.bdo_step(O, b, T, y, f0, f1, zb, whb, xpb, s_n, s_rho, s_k)
            _pose_rows(PR, b, t, R)
            event = False
            if ctrl_kind == CTRL_EVENT:
                if k == 0:                               # first plan, not an event
                    for a in range(3):
                        upb[a] = 0.0
                        latb[a] = w_obs[a] if useb == USE_EVENTS else 0.0
                    replan(Hn, Kd[b], Kb, powKb, comb, fact, R, t, y, upb,
                           estimate_in_use(useb, w_obs, latb, wz), cb, teb, e, dp, limit[b],
                           ulim[b], PR, b, L)
                for a in range(3):                       # c_{k-1} (conditioning)
                    c_prev[a] = upb[a]
                event = event_step(Hn, Kd[b], Kb, powKb, comb, fact, epsb, dwell[b], useb,
                                   R, t, y, w_obs, upb, latb, cb, teb, wz, pd, yr, e, dp,
                                   u_cmd, pdev, limit[b], ulim[b], PR, b, L)
                if cond[b]:                              # the command the design can send
                    _condition(u_cmd, CU[b], CD[b], crate[b], k == 0, c_prev,
                                            t - (k - 1) * T)
                    for a in range(3):                   # eq. (20) continues from it
                        upb[a] = u_cmd[a]
            else:
                flatness_step(Hn, qb, useb, R, y, w_obs, wz, u_cmd)
            if not math.isfinite(u_cmd[0] + u_cmd[1] + u_cmd[2]):
                status[b], ticks[b], fail_t[b] = NOT_FINITE_INPUT, k, t
                for a in range(3):
                    fail_v[b, a] = u_cmd[a]
                break
            for a in range(3):                           # actuator limits
                u[a] = min(max(u_cmd[a], lo_b[a]), hi_b[a])
            if has_act:                                  # range, rate, delay
                _command(A.low[b], A.high[b], A.step[b], A.back[b], a_hist, a_r, a_app,
                         a_sat, A.delayed[b], k, u)
            acc = 0.0                                    # x: the state measured above
            out = False
            for i in range(n):
                acc += x[i]
                out = out or abs(x[i]) > bound_b[i]
            if not math.isfinite(acc) or out:            # sim._check_state
                status[b] = NOT_FINITE_STATE if not math.isfinite(acc) else STATE_BOUND
                ticks[b], fail_t[b] = k, t
                for i in range(n):
                    fail_v[b, i] = x[i]
                break
            if has_drift:                                # the drift of physics step k sub
                drift_step(DR, target, b, k * sub * Hp[N_HYDRO], PV[b], rel, vals, Hp,
                           RB[b], set_const, mb, mi)
            if has_cur:                                  # and its currents (recorded in d)
                add_current(CUR[b], n_cur[b], Hp, qpos, qvel, Db[j * sub])
            r = row_of[k]
            if r >= 0:
                r_t[b, r] = t
                if has_drift:
                    for i in range(r_theta.shape[2]):
                        r_theta[b, r, i] = vals[i]
                for i in range(n):
                    r_x[b, r, i] = x[i]
                    r_y[b, r, i] = y[i]
                for a in range(3):
                    r_u[b, r, a] = a_app[0, a] if has_act else u[a]
                    r_sat[b, r, a] = (u[a] != u_cmd[a]) or (u[a] <= lo_b[a]) or \
                        (u[a] >= hi_b[a]) or (has_act and a_sat[a])
                    if has_act:                          # u: applied; u_cmd: the command
                        r_ucmd[b, r, a] = u[a]
                nominal_disturbance(Hp, qpos[2], Db[j * sub], w)  # d of the 1st step
                for a in range(3):
                    r_w[b, r, a] = w[a]
                if has_obs:
                    for i in range(k_obs):
                        for a in range(rho):
                            r_what[b, r, i * rho + a] = whb[i, a]
                    for i in range(r_xhat.shape[2]):     # a user observer's state estimate
                        r_xhat[b, r, i] = UX[b, i]
                for a in range(3):
                    r_z[b, r, a] = qpos[a]
                    r_yref[b, r, a] = R[0, a]
                if ctrl_kind == CTRL_EVENT:              # plan and deviation compared
                    for a in range(3):
                        r_plan[b, r, a] = pdev[a]
                    r_dev[b, r, 0] = pdev[3]
            if event:  # counted into the next kept row (every k-th tick kept)
                r_event[b, next_row[k]] += 1
            ticks[b] = k + 1
            for a in range(3):
                ub[a] = u[a]
            if k == n_ticks - 1:
                break
            failed = 0
            for s in range(sub):                         # physics, u held, eq. (28)
                i = j * sub + s
                if has_drift and s:
                    drift_step(DR, target, b, (k * sub + s) * Hp[N_HYDRO], PV[b], rel, vals,
                               Hp, RB[b], set_const, mb, mi)
                if has_cur and s:
                    add_current(CUR[b], n_cur[b], Hp, qpos, qvel, Db[i])
                failed = plant_step(Hp, Gb, bodyb, qpos, qvel, ctrl, qfrc, xfrc,
                                    a_app[s] if has_act else u,
                                    Db[i, 0], Db[i, 1], Db[i, 2], mj_step, mb, db)
                if failed == FAIL_VELOCITY:
                    n_phys[b] += 1
                if failed:
                    status[b], fail_kind[b] = PLANT_FAILURE, failed
                    fail_t[b] = n_phys[b] * HP[b, N_HYDRO]
                    for a in range(3):
                        fail_v[b, a] = qvel[a]
                    break
                n_phys[b] += 1
                if has_sens and _wants(s_want, s_buf, k * sub + s + 1):
                    ucat_state(qpos, qvel, xs)           # a delayed channel's step
                    _store(s_buf, k * sub + s + 1, xs)
            if failed:
                break


# ---- protocol ---------------------------------------------------------------------------
def _name(obj) -> str:
    return type(obj).__name__


def _inner(ctrl):
    """The controller under observer conditioning (Conditioned), or ``ctrl`` itself."""
    return ctrl.inner if _name(ctrl) == "Conditioned" else ctrl


def _identity_state(ctrl) -> bool:
    """The controller's state_from gives the measurement itself (U-CAT measures x)."""
    probe = np.array([0.5, -0.25, 2.0, 0.125, 1.5, -0.75])
    try:
        return np.array_equal(np.asarray(ctrl.state_from(probe.copy(), None), float), probe)
    except Exception:  # noqa: BLE001 - any other state map is not the kernel's
        return False


def supports(parts, scenario) -> bool:
    """Whether the kernel implements every component of this run (see :func:`unsupported`)."""
    return unsupported(parts, scenario) is None


def unsupported(parts, scenario) -> str | None:
    """Why the kernel cannot run this (None: it can). It runs UCATPlant + UCATModel, a
    BDO (any order, either form and hold), a user's CompiledObserver or no observer,
    EventFlatness (any estimate use and minimum dwell, limited replans, under observer
    conditioning or not) or FeedbackLinearization (18), the circle or transfer reference
    (mjdob/reference_tick), and any sensor and actuator model (mjdob/sensors, actuators)."""
    plant, nominal, obs, ctrl, ref = (parts.plant, parts.nominal, parts.observer,
                                      parts.controller, parts.reference)
    in_kernel = DRIFT_FIELDS if mjconst.available() else DRIFT_FIELDS[2:]
    reason = perturb.live_unsupported(getattr(parts, "live", None), in_kernel,
                                      "MuJoCo's stat.meaninertia not found",
                                      state_terms=True)
    if reason is not None:
        return reason
    if _name(plant) != "UCATPlant" or _name(nominal) != "UCATModel":
        return f"the plant {_name(plant)} / model {_name(nominal)}"
    if len(plant.extra_signals()) or np.asarray(scenario.noise).size not in (0, 1, 6):
        return "extra plant signals or a noise of another size"
    if getattr(plant, "model", None) is None or plant.model.nq != 3 or plant.model.nv != 3 \
            or plant.model.nu != 3 or np.shape(plant.B) != (3, 3):
        return "an MJCF model other than the planar hull"
    if scenario.observer.type == "none":
        if obs is not None:
            return f"the observer {_name(obs)}"
    elif isinstance(obs, CompiledObserver):
        if obs.nominal is not nominal or (obs.n, obs.rho, obs.m) != (6, 3, 3):
            return f"the compiled observer {scenario.observer.type!r} of another model"
    elif scenario.observer.type == "bdo":
        if _name(obs) != "BDO" or obs.nominal is not nominal or (obs.n, obs.rho) != (6, 3):
            return f"the observer {_name(obs)}"
    else:
        return f"observer.type {scenario.observer.type!r}"
    if not reference_tick.supported(ref):
        return f"the reference {_name(ref)}"
    if _name(ctrl) == "Conditioned":
        inner = ctrl.inner
        if _name(inner) != "EventFlatness" or np.shape(ctrl.u_max) != (3,) or \
                np.shape(ctrl.du_max) != (3,):
            return f"controller.condition on the controller {_name(inner)}"
        ctrl = inner
    elif getattr(scenario.controller, "condition", False):
        return f"controller.condition with the controller {_name(ctrl)}"
    if getattr(ctrl, "u_limit", None) is not None and (
            np.shape(ctrl.u_limit) != (3,) or tuple(ctrl.SLOWER) != SLOWER or
            ctrl.CHECKS != CHECKS):
        return "controller.limit_replans with other limits or checks than the kernel's"
    if getattr(scenario.controller, "limit_replans", False) and \
            getattr(ctrl, "u_limit", None) is None:
        return f"controller.limit_replans with the controller {_name(ctrl)}"
    if getattr(ctrl, "nominal", None) is not nominal or ctrl.reference is not ref or \
            not _identity_state(ctrl):
        return f"the controller {_name(ctrl)}"
    if _name(ctrl) == "EventFlatness":
        if tuple(ctrl.orders) == (2, 2, 2) and ctrl.use in USES:
            return None
    elif _name(ctrl) == "FeedbackLinearization":
        if list(ctrl.orders) == [2, 2, 2] and ctrl.use in ("none", "continuous"):
            return None
    return f"the controller {_name(ctrl)}"


def group_key(scenario) -> tuple:
    return ()  # every number is per member


def _pack_hydro(p) -> np.ndarray:
    row = np.zeros(N_HYDRO + 1)  # the last column: the plant's physics step (HP only)
    row[H_M11], row[H_M22], row[H_M33] = p.m11, p.m22, p.m33
    row[H_XUU], row[H_YVV], row[H_NRR], row[H_M], row[H_IZ] = p.Xuu, p.Yvv, p.Nrr, p.m, p.Iz
    return row


def _rigid_bodies(plants):
    """(kernels/mjconst rows, mj_setConst's address): for members with their own model
    copy (a drifting m or Iz) the hull's body_mass and body_inertia[., 2]; zero rows for
    the others, whose drift never writes there."""
    RB = np.zeros((len(plants), mjconst.WIDTH), dtype=np.int64)
    for b, pl in enumerate(plants):
        if getattr(pl, "_own_model", False):
            RB[b] = mjconst.row_of(pl, [("body_mass", pl.body, 0),
                                        ("body_inertia", pl.body, 2)])
    return RB, mjconst.set_const_address(RB)


def _stacked_currents(parts_list):
    """(any current, CUR (B, terms, 5), n_cur (B,)): each member's water currents
    (mjdob.disturbances.Current) as speed, direction, centre, width (0: uniform)."""
    terms = [pt.disturbances.state_terms() for pt in parts_list]
    B, most = len(parts_list), max([len(t) for t in terms] + [1])
    CUR, n_cur = np.zeros((B, most, 5)), np.array([len(t) for t in terms], dtype=np.int64)
    for b, member in enumerate(terms):
        for i, (column, term) in enumerate(member):
            if column != 0:
                raise RuntimeError("ucat kernel: a current must enter the wrench channel")
            CUR[b, i] = (term.speed, term.direction, term.center[0], term.center[1],
                         term.width or 0.0)
    return bool(n_cur.any()), CUR, n_cur


class Group:
    """Members of one group: packed numbers, running state, views of each MjData."""

    def __init__(self, parts_list, scenarios):
        from math import comb, factorial
        sc0 = scenarios[0]
        B = len(parts_list)
        self.parts, self.scenarios = parts_list, scenarios
        self.T, self.sub, self.n_ticks = sc0.dt_control, sc0.substeps, sc0.n_ticks + 1
        plants = [pt.plant for pt in parts_list]
        for pt in parts_list:   # a drifting mass writes into the member's own model copy
            if perturb.drifting(pt) & {"m", "Iz"}:
                drift.writable_model(pt.plant)
        for pl in plants:
            pl.reset()
        self.mj_step = np.uint64(base.mj_step_address())
        self.m_addr = np.array([pl.model._address for pl in plants], dtype=np.uint64)
        self.d_addr = np.array([pl.data._address for pl in plants], dtype=np.uint64)
        self.buf = np.array([[pl.data.qpos.ctypes.data, pl.data.qvel.ctypes.data,
                              pl.data.ctrl.ctypes.data, pl.data.qfrc_applied.ctypes.data,
                              pl.data.xfrc_applied.ctypes.data, pl.model.nbody]
                             for pl in plants], dtype=np.int64)
        for pl in plants:
            for a in (pl.data.qpos, pl.data.qvel, pl.data.ctrl, pl.data.qfrc_applied,
                      pl.data.xfrc_applied):
                if not (a.flags.c_contiguous and a.dtype == np.float64):
                    raise RuntimeError("ucat kernel: MjData buffers must be contiguous float64")
        self.body = np.array([pl.body for pl in plants], dtype=np.int64)
        self.HP = np.stack([_pack_hydro(pl.p) for pl in plants])
        self.HP[:, N_HYDRO] = [pl.dt for pl in plants]
        self.G = np.stack([np.asarray(pl.B, float) for pl in plants])
        self.HN = np.stack([_pack_hydro(pt.nominal.p) for pt in parts_list])
        self.bound = np.stack([np.asarray(pl.state_bound, float) for pl in plants])
        self.u_lo = np.stack([np.asarray(pl.input_low, float) for pl in plants])
        self.u_hi = np.stack([np.asarray(pl.input_high, float) for pl in plants])
        # observer: the BDO's numbers (observers/bdo_tick.BDOArrays), or inert zero rows
        obs0 = parts_list[0].observer
        self.has_obs = obs0 is not None
        k_obs = obs0.k if self.has_obs else 1
        observers = [pt.observer for pt in parts_list]
        self.O = observe.stacked([o if _name(o) == "BDO" else None for o in observers],
                                 k_obs, 3, 6, self.T)
        self.U = user.UserObservers(observers, self.T)
        self._no_xhat = np.zeros((B, 1, 0))
        # controller
        sent = [pt.controller for pt in parts_list]   # a Conditioned one or the controller
        ctrls = [_inner(c) for c in sent]
        self.ctrl_kind = CTRL_EVENT if _name(ctrls[0]) == "EventFlatness" else CTRL_FLATNESS
        self.use = np.array([USES[c.use] for c in ctrls], dtype=np.int64)
        self.K = np.ones((B, 3))
        self.powK = np.ones((B, 3, 3))
        self.eps = np.zeros(B)
        self.dwell = np.array([float(getattr(c, "min_dwell", 0.0)) for c in ctrls])
        self.q = np.zeros((B, 3, 2))
        for b, c in enumerate(ctrls):
            if self.ctrl_kind == CTRL_EVENT:
                self.K[b] = c.K
                self.eps[b] = c.eps
                for i in range(3):  # (-K)^n as fit_plan / plan_derivatives compute them
                    self.powK[b, i] = [(-c.K[i]) ** m for m in range(3)]
            else:
                self.q[b] = np.stack([np.asarray(g, float) for g in c.gains])
        self.comb = np.array([[float(comb(j, l)) for l in range(3)] for j in range(3)])
        self.fact = np.array([float(factorial(j)) for j in range(3)])
        self.PR = reference_tick.pack([pt.reference for pt in parts_list])
        self.Kd = self.K.copy()    # the design's; self.K: the plan in force's
        self._pack_limits(ctrls, sent)
        # running state
        self.z = np.zeros((B, k_obs, 3))
        self.w_hat = np.zeros((B, k_obs, 3))
        self.x_prev = np.zeros((B, 6))
        self.u_app = np.zeros((B, 3))
        self.u_prev = np.zeros((B, 3))
        self.latched = np.zeros((B, 3))
        self.coeffs = np.zeros((B, 3, 3))
        self.t_e = np.zeros(B)
        self.n_phys = np.zeros(B, dtype=np.int64)
        self.status = np.zeros(B, dtype=np.int64)
        self.ticks = np.zeros(B, dtype=np.int64)
        self.fail_kind = np.zeros(B, dtype=np.int64)
        self.fail_t = np.zeros(B)
        self.fail_v = np.zeros((B, 6))
        self._no_plan = np.zeros((B, 1, 0))   # plan, deviation: event-based control only
        # sensor and actuator models: their own records, stacked (mjdob/kernels/perturb)
        self.has_sens, self.S = perturb.stacked_sensors(parts_list, 6, self.sub)
        self.has_act, self.A = perturb.stacked_actuators(parts_list, 3, self.sub)
        self._no_ucmd = np.zeros((B, 1, 3))   # u_cmd: recorded with an actuator model only
        # drift of the eq. (28) parameters: schedules stacked, true parameter vectors
        self.has_drift, self.DR, self.target = perturb.stacked_drift(parts_list, DRIFT_FIELDS)
        self.PV = np.array([[getattr(pl.p, f) for f in DRIFT_FIELDS] for pl in plants])
        self._no_theta = np.zeros((B, 1, 0))
        self.has_cur, self.CUR, self.n_cur = _stacked_currents(parts_list)
        self.RB, self.set_const = _rigid_bodies(plants)

    def _pack_limits(self, ctrls, sent):
        """Limited replans (EventFlatness.u_limit) and conditioning (Conditioned's u_max,
        du_max) per member; inert rows where a member has neither."""
        B = len(ctrls)
        self.limit = np.array([getattr(c, "u_limit", None) is not None for c in ctrls])
        self.ulim = np.ones((B, 3))
        self.cond = np.array([_name(c) == "Conditioned" for c in sent])
        self.CU, self.CD = np.full((B, 3), np.inf), np.full((B, 3), np.inf)
        for b, (c, w) in enumerate(zip(ctrls, sent)):
            if self.limit[b]:
                self.ulim[b] = c.u_limit
            if self.cond[b]:
                self.CU[b], self.CD[b] = w.u_max, w.du_max
        self.crate = np.isfinite(self.CD).any(axis=1) & self.cond

    def run(self, k0, k1, D, N, rec):
        if self.has_cur and not (D.flags.c_contiguous and D.dtype == np.float64):
            raise RuntimeError("ucat kernel: the currents are added into the driver's "
                               "disturbance block in place; it must be contiguous float64")
        D = np.ascontiguousarray(D, dtype=float)
        N = np.ascontiguousarray(N, dtype=float)
        a = rec.arrays
        base.parallel_members(
            run_members, len(self.status), k0, k1, self.n_ticks, self.T, self.sub, D, N,
            rec.row_of, rec.next_row, self.ctrl_kind, self.has_obs, self.mj_step, self.m_addr,
            self.d_addr, self.buf, self.body, self.HP, self.G, self.HN, self.bound,
            self.u_lo, self.u_hi, self.O, self.PR, self.Kd, self.K,
            self.powK, self.comb, self.fact, self.eps, self.dwell, self.use, self.q,
            self.z, self.w_hat, self.x_prev, self.u_app, self.u_prev, self.latched,
            self.coeffs, self.t_e, self.n_phys, self.status, self.ticks, self.fail_kind,
            self.fail_t, self.fail_v, a["t"], a["x"], a["y"], a["u"], a["saturated"],
            a["w"], a["w_hat"], a["z"], a["y_ref"], a["event"],
            a.get("plan", self._no_plan), a.get("deviation", self._no_plan),
            self.has_sens, self.S, perturb.sensor_draws(self.parts, k1 - k0, 6), self.has_act,
            self.A, a.get("u_cmd", self._no_ucmd), self.has_drift, self.DR, self.target,
            self.PV, a.get("theta", self._no_theta), self.has_cur, self.CUR, self.n_cur,
            self.U.any, self.U.P, self.U.S, self.U.X, self.U.addr,
            a.get("x_hat", self._no_xhat), self.RB, self.set_const, self.limit, self.ulim,
            self.cond, self.CU, self.CD, self.crate, min_per_thread=1)
        for pt, n in zip(self.parts, self.n_phys):  # the plants' own step counters
            pt.plant.k = int(n)
            pt.plant.t = pt.plant.k * pt.plant.dt

    def failure_text(self, b) -> str:
        code, t = int(self.status[b]), float(self.fail_t[b])
        plant = self.parts[b].plant
        if code == NOT_FINITE_STATE:
            return f"PlantFailure: plant state is not finite at t = {t:.6g} s"
        if code == STATE_BOUND:  # as sim._check_state words it
            x, bound, sig = self.fail_v[b], plant.state_bound, plant.state_signals
            i = int(np.argmax(np.abs(x) / bound))
            return (f"PlantFailure: diverged: |{sig.labels[i]}| = {abs(x[i]):.4g} "
                    f"{sig.units[i]} exceeds the plant's validity bound {bound[i]:.4g} at "
                    f"t = {t:.6g} s")
        if code == NOT_FINITE_INPUT:
            u_cmd = self.fail_v[b, :3].copy()
            return (f"PlantFailure: controller returned a non-finite input {u_cmd} at "
                    f"t = {t:.6g} s")
        if code == PLANT_FAILURE:  # UCATPlant.step's messages
            if self.fail_kind[b] == FAIL_ACCEL:
                return f"PlantFailure: ucat: non-finite acceleration at t = {t:.6g} s"
            qvel = self.fail_v[b, :3].copy()
            return f"PlantFailure: ucat: velocity diverged ({qvel}) at t = {t:.6g} s"
        return ""

    def close(self):
        """A member's own model copy gets its built mass and inertia back (the kernel
        drifted them there; plant.p still holds the built values)."""
        for pt in self.parts:
            pl = pt.plant
            if getattr(pl, "_own_model", False):
                pl.model.body_mass[pl.body] = pl.p.m
                pl.model.body_inertia[pl.body, 2] = pl.p.Iz
                drift.refresh_constants(pl)
