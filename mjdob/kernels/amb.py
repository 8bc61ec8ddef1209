"""Compiled closed loop of the active magnetic bearing (paper Sec. 4.2): plant (24), BDO (4)
of any order k (paper: k = 2, eq. (27)) or no observer, feedback linearization (25)-(26)
behind the x4 singularity guard, setpoint reference.

The plant is either the MuJoCo rotor (``engine = "mujoco"``: ``mj_step`` called from
compiled code on each member's own MjModel/MjData, the fluxes integrated exactly per magnet
with the mid-step gap, as :class:`mjdob.plants.amb.AMBPlant` does) or eq. (24) itself
(``engine = "ode"``: RK4 with the touchdown stop, :class:`~mjdob.plants.amb.AMBODEPlant`).
Every floating-point expression below is written in the order of the Python component it
replaces, so that a member reproduces :func:`mjdob.sim.run` tick for tick.

Per-member numbers are packed at construction into rows of small float arrays whose
columns are named by the module constants below (``P_*`` true plant, ``NOM_*`` nominal
model, ``C_*`` controller); the member state lives in arrays the kernel updates in place.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from ..plants.amb import SPIN_ANGLE0, AMBFluxModel  # the ODE plant's spin angle
from .. import drift
from . import base, mjconst, observe, perturb
from .jitcache import jit

_call2 = base.call2()
_as_ptr = base.as_ptr()
_delay_bias, _sample = perturb.sensor_delay_bias, perturb.sensor_sample
_store, _wants, _command = perturb.sensor_store, perturb.sensor_wants, perturb.actuator_command
_drift_values = perturb.drift_values
#: the true parameters the kernel drifts, in its order: eq. (24)'s constants; m, the
#: unbalance's mass and radius live in the MuJoCo rotor too (the member's own model copy,
#: kernels/mjconst), the spin speed in the spin drive's set point (ctrl[0])
DRIFT_FIELDS = ("s0", "R", "N", "mu0", "A", "kf", "m", "unbalance_mass", "unbalance_radius",
                "spin_speed")
#: the ones written into the MuJoCo model
MODEL_FIELDS = ("m", "unbalance_mass", "unbalance_radius")

# ---- packed columns ----------------------------------------------------------------------
# true plant (both engines; unused columns stay 0)
P_KFORCE, P_TH1, P_TH2, P_TH3, P_M, P_N, P_INVN, P_H, P_CLEAR, P_MUE, P_HAS_UNB, \
    P_UNB_MASS = range(12)
N_P = 12
# nominal model (24): theta1..3, m, N
NOM_TH1, NOM_TH2, NOM_TH3, NOM_M, NOM_N = range(5)
# controller (18), (25)-(26): gains, setpoints, guard, estimate use
# and C_FLUX: (25) also cancels the flux-channel estimates e3, e4 (controller.flux_estimate)
(C_Q10, C_Q11, C_Q12, C_Q20, C_R1, C_R2, C_X4MIN, C_GUARD, C_GUARD_INDEX,
 C_USE, C_FLUX) = range(11)
N_C = 11
# float member state: fluxes of magnet 1 and 2, magnetic force of the last step, guard
# sign, input applied over the last period (u1, u2)
S_PHI1, S_PHI2, S_FORCE, S_SIGN, S_U1, S_U2 = range(6)
# integer member state: physics steps taken, touchdowns, steps in contact, in contact now
I_STEPS, I_TOUCHDOWNS, I_CONTACT_STEPS, I_IN_CONTACT = range(4)
# MuJoCo addresses per member: mj_step arguments and the MjData buffers viewed
A_MODEL, A_DATA, A_QPOS, A_QVEL, A_QACC, A_QFRC, A_XFRC, A_CTRL = range(8)
# MuJoCo indices per member: qpos/dof of x1 and spin, rotor body, buffer sizes
J_QX, J_VX, J_QS, J_VS, J_ROTOR, J_NQ, J_NV, J_NBODY, J_NU = range(9)
# recorded extras (mjdob.plants.amb.EXTRA)
E_SPIN, E_SPIN_RATE, E_FMAG, E_CONTACT, E_TOUCHDOWNS, E_TOUCHDOWN_TIME = range(6)


# ---- plant ---------------------------------------------------------------------------------
@jit
def rhs24(th1, th2, th3, m, N, x1, x2, x3, x4, u1, u2, w):
    """Eq. (24): (x1', x2', x3', x4'), as :func:`mjdob.plants.amb.rhs`."""
    return (x2, th1 * x3 * x4 + w / m, u1 / N + th2 * x3 + th3 * x1 * x4,
            u2 / N + th2 * x4 + th3 * x1 * x3)


@jit
def drift_step(DR, target, b, t, pv, rel, vals, pp, rb, set_const, model, mi, ctrl):
    """Member b's drifting true parameters at time t (drift.drift_values) into its
    parameter vector ``pv`` (DRIFT_FIELDS order) and eq. (24)'s constants in its row
    (as AMBParams.theta1..3 and the plant compute them). A new m, unbalance mass or
    radius also goes into the MuJoCo rotor's own model copy as the rotor's mass
    m - unbalance_mass, the unbalance's mass and its x position (``rb``: its
    kernels/mjconst row, zero for the ODE engine; ``mi``: scratch of 3), and the spin
    speed into the spin drive's set point ``ctrl[0]`` (None for the ODE engine), as
    AMBRotorPlant.set_true_params does."""
    _drift_values(DR.param[b], DR.shape[b], DR.start[b], DR.amount[b], DR.duration[b],
                  DR.period[b], DR.base[b], t, rel, vals)
    m_old, mu_old, ru_old = pv[6], pv[7], pv[8]
    for i in range(vals.shape[0]):
        if target[b, i] >= 0:
            pv[target[b, i]] = vals[i]
    pp[P_M] = pv[6]
    pp[P_UNB_MASS] = pv[7]
    pp[P_MUE] = pv[7] * pv[8]
    pp[P_HAS_UNB] = 0.0 if pv[7] == 0 else 1.0
    if (pv[6] != m_old or pv[7] != mu_old or pv[8] != ru_old) and rb[mjconst.SCRATCH] != 0:
        mi[0], mi[1], mi[2] = pv[6] - pv[7], pv[7], pv[8]
        mjconst.write_and_refresh(rb, mi, set_const, model)
    if ctrl.shape[0] > 0:
        ctrl[0] = pv[9]
    s0, R, N, mu0, A, kf, m = pv[0], pv[1], pv[2], pv[3], pv[4], pv[5], pv[6]
    pp[P_KFORCE] = kf / (mu0 * A)
    pp[P_TH1] = kf / (mu0 * m * A)
    pp[P_TH2] = -2.0 * s0 * R / (mu0 * N**2 * A)
    pp[P_TH3] = 2.0 * R / (mu0 * N**2 * A)
    pp[P_N], pp[P_INVN] = N, 1.0 / N


@jit
def amb_state(ode, xode, qpos, qvel, qx, vx, fs, x):
    """x = (x1, x2, x3, x4): the ODE plant's state, or the rotor's joint and the fluxes
    phi1 + phi2, phi1 - phi2 (AMBPlant.state)."""
    if ode:
        for i in range(4):
            x[i] = xode[i]
    else:
        x[0] = qpos[qx]
        x[1] = qvel[vx]
        x[2] = fs[S_PHI1] + fs[S_PHI2]
        x[3] = fs[S_PHI1] - fs[S_PHI2]


@jit
def count_contact(ist, x1, clearance):
    """Touchdown bookkeeping after a physics step: a new touchdown when |x1| reaches the
    clearance from free flight; steps spent there."""
    touching = abs(x1) >= clearance
    if touching and ist[I_IN_CONTACT] == 0:
        ist[I_TOUCHDOWNS] += 1
    if touching:
        ist[I_CONTACT_STEPS] += 1
    ist[I_IN_CONTACT] = 1 if touching else 0


@jit
def mujoco_physics_step(step_fn, model, data, qpos, qfrc, xfrc, qx, vx, xfrc_x, pp, fs, ist,
                        u1, u2, d_force):
    """One physics step of the MuJoCo rotor (AMBPlant.step): magnetic force
    ``kf x3 x4 / (mu0 A) = m th1 x3 x4`` of eq. (24) on joint x1, disturbance force on the
    rotor, ``mj_step``, then each magnet's flux ``phi' = a phi + u/N`` (a = th2 -+ th3 x1,
    the gap held at its mid-step value) integrated exactly over the step."""
    x1 = qpos[qx]
    p1 = fs[S_PHI1]
    p2 = fs[S_PHI2]
    force = pp[P_KFORCE] * (p1 + p2) * (p1 - p2)
    fs[S_FORCE] = force
    qfrc[vx] = force
    xfrc[xfrc_x] = d_force
    _call2(step_fn, model, data)
    x1n = qpos[qx]
    h = pp[P_H]
    b = pp[P_TH3] * 0.5 * (x1 + x1n)
    a1 = pp[P_TH2] + b
    a2 = pp[P_TH2] - b
    e1 = math.expm1(a1 * h)
    e2 = math.expm1(a2 * h)
    invN = pp[P_INVN]
    fs[S_PHI1] = p1 + e1 * (p1 + 0.5 * (u1 + u2) * invN / a1)
    fs[S_PHI2] = p2 + e2 * (p2 + 0.5 * (u1 - u2) * invN / a2)
    ist[I_STEPS] += 1
    count_contact(ist, x1n, pp[P_CLEAR])


@jit
def ode_physics_step(x, pp, ist, u1, u2, w):
    """One RK4 step of eq. (24) with the true parameters (AMBODEPlant.step), u and w held;
    touchdown is an inelastic stop at the clearance."""
    th1, th2, th3, m, N, h = pp[P_TH1], pp[P_TH2], pp[P_TH3], pp[P_M], pp[P_N], pp[P_H]
    a1, a2, a3, a4 = x[0], x[1], x[2], x[3]
    k11, k12, k13, k14 = rhs24(th1, th2, th3, m, N, a1, a2, a3, a4, u1, u2, w)
    k21, k22, k23, k24 = rhs24(th1, th2, th3, m, N, a1 + 0.5 * h * k11, a2 + 0.5 * h * k12,
                               a3 + 0.5 * h * k13, a4 + 0.5 * h * k14, u1, u2, w)
    k31, k32, k33, k34 = rhs24(th1, th2, th3, m, N, a1 + 0.5 * h * k21, a2 + 0.5 * h * k22,
                               a3 + 0.5 * h * k23, a4 + 0.5 * h * k24, u1, u2, w)
    k41, k42, k43, k44 = rhs24(th1, th2, th3, m, N, a1 + h * k31, a2 + h * k32,
                               a3 + h * k33, a4 + h * k34, u1, u2, w)
    x[0] = a1 + h / 6 * (k11 + 2 * k21 + 2 * k31 + k41)
    x[1] = a2 + h / 6 * (k12 + 2 * k22 + 2 * k32 + k42)
    x[2] = a3 + h / 6 * (k13 + 2 * k23 + 2 * k33 + k43)
    x[3] = a4 + h / 6 * (k14 + 2 * k24 + 2 * k34 + k44)
    c = pp[P_CLEAR]
    if abs(x[0]) >= c:
        x[0] = math.copysign(c, x[0])
        if x[1] * x[0] > 0:
            x[1] = 0.0
    ist[I_STEPS] += 1
    count_contact(ist, x[0], c)


@jit
def unbalance_force(pp, spin, spin_rate, spin_acc):
    """Radial force of the spinning mass unbalance on the rotor centre,
    ``m_u e (theta'^2 cos theta + theta'' sin theta)`` (AMBPlant.unbalance_force)."""
    if pp[P_HAS_UNB] == 0.0:
        return 0.0
    return pp[P_MUE] * (spin_rate * spin_rate * math.cos(spin) + spin_acc * math.sin(spin))


# ---- observer -----------------------------------------------------------------------------
@jit
def nominal_drift(nom, x, u1, u2, f):
    """f = AMBModel.dynamics(x, u, 0): eq. (24) with nominal constants and w = 0."""
    f[0], f[1], f[2], f[3] = rhs24(nom[NOM_TH1], nom[NOM_TH2], nom[NOM_TH3], nom[NOM_M],
                                   nom[NOM_N], x[0], x[1], x[2], x[3], u1, u2, 0.0)


# ---- controller ---------------------------------------------------------------------------
@jit
def flatness_input(nom, cp, y, w, w_dot):
    """Eqs. (18), (25)-(26) with y = x: flat outputs (x1, x2, th1 x3 x4 + w/m) and x4,
    ``v_i = r_i^(r_i) - q_i . (y_i - r_i)`` for constant references, then the input (25)
    giving ``y1''' = v1``, ``y2' = v2``. Returns (u1, u2)."""
    th1, th2, th3, m, N = nom[NOM_TH1], nom[NOM_TH2], nom[NOM_TH3], nom[NOM_M], nom[NOM_N]
    x1, x2, x3, x4 = y[0], y[1], y[2], y[3]
    y1dd = th1 * x3 * x4 + w / m                         # (26)
    v1 = 0.0 - (cp[C_Q10] * (x1 - cp[C_R1]) + cp[C_Q11] * (x2 - 0.0)
                + cp[C_Q12] * (y1dd - 0.0))              # (18), output 1, r = 3
    v2 = 0.0 - cp[C_Q20] * (x4 - cp[C_R2])               # (18), output 2, r = 1
    u1 = N * (v1 / (th1 * x4) - th2 * x3 - th3 * x1 * x4 - x3 * v2 / x4
              - w_dot / (m * th1 * x4))                  # (25)
    u2 = N * (v2 - th2 * x4 - th3 * x1 * x3)
    return u1, u2


# ---- one tick, shared by both engines ----------------------------------------------------
@jit
def control_tick(k, t, x, y, fs, z, w_hat, x_prev, O, b, has_obs, nom_obs, nom_ctrl,
                 cp, lo, hi, bound, T, u, sat, f0, f1, s_n, s_rho, s_k):
    """Measurement y (noise added) -> observer -> guarded controller -> input check ->
    clip -> state check, in the order of sim._loop. Writes u and the saturated flags;
    returns a failure code of :mod:`.base` (0: go on). The BDO has rho = 1 channel (the
    force, (27)) or 3 (force, e3, e4: observer.lumped = "flux", docs/FLUX_OBSERVER.md);
    the force's estimate and rate are column 0 either way."""
    if has_obs:                  # BDO (4): reset / update (observers/bdo_tick)
        if k == 0:
            observe.bdo_start(O.L[b], O.w0[b], y, z, w_hat, x_prev)
        else:                    # the nominal drift of (24) at both ends, u held
            nominal_drift(nom_obs, x_prev, fs[S_U1], fs[S_U2], f0)
            nominal_drift(nom_obs, y, fs[S_U1], fs[S_U2], f1)
            observe.bdo_step(O, b, T, y, f0, f1, z, w_hat, x_prev, s_n, s_rho, s_k)
    gi = int(cp[C_GUARD_INDEX])
    if k == 0:
        fs[S_SIGN] = 1.0 if y[gi] >= 0 else -1.0
    if cp[C_GUARD] != 0.0 and fs[S_SIGN] * y[gi] < cp[C_X4MIN]:
        return base.PLANT_FAILURE  # x4 guard of (25): raised before an input exists
    w = 0.0
    w_dot = 0.0
    if cp[C_USE] != 0.0 and has_obs:
        w = w_hat[0, 0]
        if w_hat.shape[0] > 1:
            w_dot = w_hat[1, 0]
    uc1, uc2 = flatness_input(nom_ctrl, cp, y, w, w_dot)
    if cp[C_FLUX] != 0.0 and cp[C_USE] != 0.0 and has_obs:   # AMBFluxModel.flat_input
        uc1 = uc1 - nom_ctrl[NOM_N] * w_hat[0, 1]
        uc2 = uc2 - nom_ctrl[NOM_N] * w_hat[0, 2]
    if not math.isfinite(uc1 + uc2):
        u[0] = uc1
        u[1] = uc2
        return base.NOT_FINITE_INPUT
    u[0] = min(max(uc1, lo[0]), hi[0])
    u[1] = min(max(uc2, lo[1]), hi[1])
    sat[0] = 1 if (u[0] != uc1) or (u[0] <= lo[0]) or (u[0] >= hi[0]) else 0
    sat[1] = 1 if (u[1] != uc2) or (u[1] <= lo[1]) or (u[1] >= hi[1]) else 0
    if not math.isfinite(x[0] + x[1] + x[2] + x[3]):
        return base.NOT_FINITE_STATE
    for i in range(4):
        if abs(x[i]) > bound[i]:
            return base.STATE_BOUND
    return base.OK


@jit
def record_row(r, b, t, x, y, u, sat, w, w_hat, zr, yr, extra, rec_t, rec_x, rec_y, rec_u,
               rec_sat, rec_w, rec_w_hat, rec_z, rec_yref, rec_extra):
    """Row r of member b: t, x, y, u, saturated, w, w_hat, z = (x1, x4), y_ref, extras."""
    rec_t[b, r] = t
    for i in range(4):
        rec_x[b, r, i] = x[i]
        rec_y[b, r, i] = y[i]
    for i in range(2):
        rec_u[b, r, i] = u[i]
        rec_sat[b, r, i] = sat[i]
        rec_yref[b, r, i] = yr[i]
    rec_z[b, r, 0] = x[0]
    rec_z[b, r, 1] = x[3]
    rec_w[b, r, 0] = w
    rho = w_hat.shape[1]
    for i in range(rec_w_hat.shape[2] // rho):   # (w, w', ..) per order, channels inside
        for a in range(rho):
            rec_w_hat[b, r, i * rho + a] = w_hat[i, a]
    for i in range(6):
        rec_extra[b, r, i] = extra[i]


@jit
def save_failure(b, k, code, x, y, u, status, ticks, fail_x, fail_y, fail_u):
    """Member b stops at tick k (its row k is not recorded); keep what the text needs."""
    status[b] = code
    ticks[b] = k
    fail_x[b, :] = x
    fail_y[b, :] = y
    fail_u[b, 0] = u[0]
    fail_u[b, 1] = u[1]


# ---- member loops --------------------------------------------------------------------------
@jit
def run_members(lo_b, hi_b, ode, k0, k1, n_last, sub, T, step_fn, D, N, noisy, row_of, addr,
                jidx, pp, fs, ist, xode, O, has_obs, nom_obs, nom_ctrl, cp, lim_lo,
                lim_hi, bound, yref, z, w_hat, x_prev, fail_pre, y0, status, ticks, fail_x,
                fail_y, fail_u, rec_t, rec_x, rec_y, rec_u, rec_sat, rec_w, rec_w_hat, rec_z,
                rec_yref, rec_extra, has_sens, S, SD, has_act, A, rec_ucmd, has_drift, DR,
                target, PV, rec_theta, RB, set_const):
    """Ticks k0 <= k < k1 of the running members lo_b <= b < hi_b (sim._loop per member):
    measure, observe, control, check, record, then ``sub`` physics steps with the chunk's
    disturbance rows ``D[b, (k - k0) * sub + j]``. ``ode``: eq. (24) plant instead of
    MuJoCo. ``fail_pre`` keeps the observer state before each update and the previous
    input, for the failure text. ``S``, ``A``: the members' SensorArrays and
    ActuatorArrays (mjdob/sensors, actuators), ``SD`` the sensor's uniforms; ``DR`` the
    drift schedules (mjdob/drift), ``target`` where each drifting parameter goes in
    ``PV``, the members' true parameters in DRIFT_FIELDS order."""
    rel, vals = np.empty(DR.base.shape[1]), np.empty(DR.base.shape[1])
    x = np.empty(4)
    xs = np.empty(4)
    y = np.empty(4)
    u = np.empty(2)
    sat = np.zeros(2, dtype=np.uint8)
    rho = z.shape[2]
    f0, f1, s_n, s_rho, mi = np.empty(4), np.empty(4), np.empty(4), np.empty(rho), np.empty(3)
    s_k = np.empty((max(z.shape[1], 1), rho))
    extra = np.empty(6)
    no_ctrl = np.empty(0)
    nobs = z.shape[1] * rho
    for b in range(lo_b, hi_b):
        if status[b] != base.OK:
            continue
        if not ode:
            qpos = numba.carray(_as_ptr(addr[b, A_QPOS]), jidx[b, J_NQ])
            qvel = numba.carray(_as_ptr(addr[b, A_QVEL]), jidx[b, J_NV])
            qacc = numba.carray(_as_ptr(addr[b, A_QACC]), jidx[b, J_NV])
            qfrc = numba.carray(_as_ptr(addr[b, A_QFRC]), jidx[b, J_NV])
            xfrc = numba.carray(_as_ptr(addr[b, A_XFRC]), 6 * jidx[b, J_NBODY])
            ctrl = numba.carray(_as_ptr(addr[b, A_CTRL]), jidx[b, J_NU])
        else:  # never read for the ODE plant; typed like the views above
            qpos = qvel = qacc = qfrc = xfrc = xode[b]
            ctrl = no_ctrl
        model, data = addr[b, A_MODEL], addr[b, A_DATA]
        qx, vx, qs, vs = jidx[b, J_QX], jidx[b, J_VX], jidx[b, J_QS], jidx[b, J_VS]
        xfrc_x = 6 * jidx[b, J_ROTOR]
        pb, fsb, istb = pp[b], fs[b], ist[b]
        s_buf, s_want, s_flags, s_last = S.buf[b], S.want[b], S.flags[b], S.last[b]
        a_app, a_sat = A.applied[b], A.saturated[b]
        done = False
        for k in range(k0, k1):
            t = k * T
            j0 = (k - k0) * sub
            amb_state(ode, xode[b], qpos, qvel, qx, vx, fsb, x)
            if has_sens:                                 # delay, bias; noise; the rest
                _delay_bias(S.steps[b], s_buf, S.bias[b], s_flags, k * sub, x, y)
                for i in range(4):
                    y[i] = y[i] + N[b, k - k0, i] if noisy[b] else y[i]
                _sample(S.outlier_prob[b], S.outlier_size[b], S.quantum[b], S.dropout[b],
                        s_flags, s_last, SD[b, k - k0], k, y)
            else:
                for i in range(4):
                    y[i] = x[i] + N[b, k - k0, i] if noisy[b] else x[i]
            if k == 0:
                y0[b, :] = y
            for i in range(z.shape[1]):
                for a in range(rho):
                    fail_pre[b, i * rho + a] = z[b, i, a]
                    fail_pre[b, nobs + i * rho + a] = w_hat[b, i, a]
            for i in range(4):
                fail_pre[b, 2 * nobs + i] = x_prev[b, i]
            fail_pre[b, 2 * nobs + 4] = fsb[S_U1]
            fail_pre[b, 2 * nobs + 5] = fsb[S_U2]
            code = control_tick(k, t, x, y, fsb, z[b], w_hat[b], x_prev[b], O, b, has_obs,
                                nom_obs[b], nom_ctrl[b], cp[b], lim_lo[b], lim_hi[b],
                                bound[b], T, u, sat, f0, f1, s_n, s_rho, s_k)
            if code != base.OK:
                save_failure(b, k, code, x, y, u, status, ticks, fail_x, fail_y, fail_u)
                done = True
                break
            d0 = D[b, j0, 0]  # held over the tick's first physics step
            if has_drift:                                # the drift of physics step k sub
                drift_step(DR, target, b, k * sub * pb[P_H], PV[b], rel, vals, pb, RB[b],
                           set_const, model, mi, ctrl)
            if has_act:                                  # range, rate, delay
                _command(A.low[b], A.high[b], A.step[b], A.back[b], A.hist[b], A.r[b], a_app,
                         a_sat, A.delayed[b], k, u)
            r = row_of[k]
            if r >= 0:
                if ode:
                    w = d0
                    extra[E_SPIN] = SPIN_ANGLE0
                    extra[E_SPIN_RATE] = 0.0
                    extra[E_FMAG] = pb[P_M] * pb[P_TH1] * x[2] * x[3]
                else:
                    w = d0 + unbalance_force(pb, qpos[qs], qvel[vs], qacc[vs])
                    extra[E_SPIN] = qpos[qs]
                    extra[E_SPIN_RATE] = qvel[vs]
                    extra[E_FMAG] = fsb[S_FORCE]
                extra[E_CONTACT] = float(istb[I_IN_CONTACT])
                extra[E_TOUCHDOWNS] = float(istb[I_TOUCHDOWNS])
                extra[E_TOUCHDOWN_TIME] = istb[I_CONTACT_STEPS] * pb[P_H]
                record_row(r, b, t, x, y, a_app[0] if has_act else u, sat, w, w_hat[b], x,
                           yref[b], extra, rec_t, rec_x, rec_y, rec_u, rec_sat, rec_w,
                           rec_w_hat, rec_z, rec_yref, rec_extra)
                if has_act:                              # u: applied; u_cmd: the command
                    for i in range(2):
                        rec_sat[b, r, i] = rec_sat[b, r, i] | a_sat[i]
                        rec_ucmd[b, r, i] = u[i]
                if has_drift:
                    for i in range(rec_theta.shape[2]):
                        rec_theta[b, r, i] = vals[i]
            if k == n_last:
                ticks[b] = n_last + 1
                done = True
                break
            u1, u2 = u[0], u[1]
            for j in range(sub):
                if has_drift and j:
                    drift_step(DR, target, b, (k * sub + j) * pb[P_H], PV[b], rel, vals, pb,
                               RB[b], set_const, model, mi, ctrl)
                p1, p2 = (a_app[j, 0], a_app[j, 1]) if has_act else (u1, u2)
                if ode:
                    ode_physics_step(xode[b], pb, istb, p1, p2, D[b, j0 + j, 0])
                else:
                    mujoco_physics_step(step_fn, model, data, qpos, qfrc, xfrc, qx, vx,
                                        xfrc_x, pb, fsb, istb, p1, p2, D[b, j0 + j, 0])
                if has_sens and _wants(s_want, s_buf, k * sub + j + 1):
                    amb_state(ode, xode[b], qpos, qvel, qx, vx, fsb, xs)   # a delayed
                    _store(s_buf, k * sub + j + 1, xs)                     # channel's step
            fsb[S_U1] = u1
            fsb[S_U2] = u2
        if not done:
            ticks[b] = k1


# ---- Python side ---------------------------------------------------------------------------
def _is_constant_stack(ref) -> bool:
    """A ``Stack`` of ``Constant`` references with two columns in all (x1, x4)."""
    parts = getattr(ref, "parts", None)
    if type(ref).__name__ != "Stack" or not isinstance(parts, tuple):
        return False
    if not all(type(p).__name__ == "Constant" for p in parts):
        return False
    return sum(len(p.value) for p in parts) == 2


def _guard_of(ctrl):
    """(inner controller, guarded index, threshold) of the x4 guard of (25), for the old
    ``plants.amb._GuardedFlatness`` (``x4_min``) and ``controllers.flatness.GuardedFlatness``
    (``index``, ``threshold``); (ctrl, None, None) for an unguarded controller."""
    name = type(ctrl).__name__
    if name not in ("_GuardedFlatness", "GuardedFlatness"):
        return ctrl, None, None
    if hasattr(ctrl, "threshold"):
        return ctrl.inner, int(getattr(ctrl, "index", 3)), float(ctrl.threshold)
    return ctrl.inner, 3, float(ctrl.x4_min)


def _is_amb_flatness(inner) -> bool:
    from ..plants.amb import AMBFluxModel, AMBModel
    if type(inner).__name__ != "FeedbackLinearization":
        return False
    if type(getattr(inner, "nominal", None)) not in (AMBModel, AMBFluxModel):
        return False
    if getattr(inner, "use", None) not in ("none", "continuous"):
        return False
    gains = getattr(inner, "gains", None)
    if gains is None or [len(q) for q in gains] != [3, 1]:
        return False
    probe = np.arange(1.0, 5.0)
    try:
        same = np.array_equal(inner.state_from(probe, None), probe)  # y = x, as (27) needs
    except Exception:
        return False
    return bool(same) and _is_constant_stack(inner.reference)


def supports(parts, scenario) -> bool:
    """Whether the kernel implements every component of this run (see :func:`unsupported`)."""
    return unsupported(parts, scenario) is None


def unsupported(parts, scenario) -> str | None:
    """Why the kernel cannot run this (None: it can). It runs AMBPlant / AMBODEPlant, no
    observer or a BDO on the AMB model (either form and hold) or on its flux-channel form
    (observer.lumped = "flux", AMBFluxModel), the (guarded) feedback linearization
    (25)-(26), with the flux estimates cancelled or not (controller.flux_estimate), the
    setpoint reference, and any sensor and actuator model (mjdob/sensors, actuators)."""
    from ..observers.bdo import BDO
    from ..plants.amb import AMBFluxModel, AMBModel, AMBODEPlant, AMBPlant
    plant, obs = parts.plant, parts.observer
    in_kernel = DRIFT_FIELDS if mjconst.available() else \
        tuple(f for f in DRIFT_FIELDS if f not in MODEL_FIELDS)
    reason = perturb.live_unsupported(getattr(parts, "live", None), in_kernel,
                                      "MuJoCo's stat.meaninertia not found")
    if reason is not None:
        return reason
    if type(plant) not in (AMBPlant, AMBODEPlant) or type(parts.nominal) is not AMBModel:
        return f"the plant {type(plant).__name__} / model {type(parts.nominal).__name__}"
    if plant.input_low.shape != (2,) or plant.input_high.shape != (2,):
        return "input limits of another size"
    if scenario.observer.lumped not in ("", "flux"):
        return f"observer.lumped {scenario.observer.lumped!r}"
    if obs is not None:
        model, rho = ((AMBFluxModel, 3) if scenario.observer.lumped else (AMBModel, 1))
        if type(obs) is not BDO or type(obs.nominal) is not model:
            return f"the observer {type(obs).__name__}"
        if obs.g2.shape != (4, rho) or np.asarray(obs.L).shape != (obs.k, rho, 4):
            return "a BDO of another shape"
    inner, index, _ = _guard_of(parts.controller)
    if getattr(scenario.controller, "flux_estimate", False) and (
            obs is None or obs.rho != 3 or type(getattr(inner, "nominal", None)) is not
            AMBFluxModel):
        return "controller.flux_estimate without the flux-channel BDO"
    if index is not None and not 0 <= index < 4:
        return "a guard on another signal"
    if not _is_amb_flatness(inner):
        return f"the controller {type(parts.controller).__name__}"
    if not _is_constant_stack(parts.reference):
        return f"the reference {type(parts.reference).__name__}"
    if np.asarray(scenario.noise, dtype=float).size not in (0, 1, 4):
        return "a noise of another size"   # the generic loop refuses it with its error
    if scenario.substeps < 1 or len(plant.channels) != 1:
        return "another disturbance channel layout"
    return None


def group_key(scenario) -> tuple:
    """The engine (MuJoCo rotor or eq. (24)) is one compiled path per group."""
    return ("engine", scenario.params.engine)


def _constants(ref) -> np.ndarray:
    return np.concatenate([np.asarray(p.value, float) for p in ref.parts])


def _nominal_row(model) -> list[float]:
    th1, th2, th3 = model.th
    return [th1, th2, th3, model.p.m, model.p.N]


class Group:
    """Members of one AMB group: packed parameters, member state, the compiled loop."""

    def __init__(self, parts_list, scenarios):
        import mujoco

        from ..plants.amb import AMBODEPlant
        self.parts, self.scenarios = parts_list, scenarios
        sc0 = scenarios[0]
        B = len(parts_list)
        self.B, self.T, self.sub = B, sc0.dt_control, sc0.substeps
        self.n_ticks = sc0.n_ticks + 1
        self.ode = type(parts_list[0].plant) is AMBODEPlant
        obs0 = parts_list[0].observer
        self.has_obs = obs0 is not None
        k = obs0.k if self.has_obs else 0
        self.k_obs = k
        self.rho = obs0.rho if self.has_obs else 1   # 3 with the flux channels
        self.status = np.zeros(B, dtype=np.int64)
        self.ticks = np.zeros(B, dtype=np.int64)
        self.pp = np.zeros((B, N_P))
        self.fs = np.zeros((B, 6))
        self.ist = np.zeros((B, 4), dtype=np.int64)
        self.xode = np.zeros((B, 4))
        self.addr = np.zeros((B, 8), dtype=np.int64)
        self.jidx = np.zeros((B, 9), dtype=np.int64)
        # the BDO's numbers (observers/bdo_tick.BDOArrays), or inert zero rows
        self.O = observe.stacked([pt.observer for pt in parts_list], max(k, 1), self.rho, 4,
                                 self.T)
        self.nom_obs = np.zeros((B, 5))
        self.nom_ctrl = np.zeros((B, 5))
        self.cp = np.zeros((B, N_C))
        self.lim_lo = np.zeros((B, 2))
        self.lim_hi = np.zeros((B, 2))
        self.bound = np.full((B, 4), np.inf)
        self.yref = np.zeros((B, 2))
        self.noisy = np.zeros(B, dtype=np.bool_)
        self.z = np.zeros((B, k, self.rho))
        self.w_hat = np.zeros((B, k, self.rho))
        self.x_prev = np.zeros((B, 4))
        self.fail_pre = np.zeros((B, 2 * k * self.rho + 6))
        self.fail_x = np.zeros((B, 4))
        self.fail_y = np.zeros((B, 4))
        self.fail_u = np.zeros((B, 2))
        self.y0 = np.zeros((B, 4))
        for pt in parts_list:   # a drifting mass writes into the member's own model copy
            if not self.ode and perturb.drifting(pt) & set(MODEL_FIELDS):
                drift.writable_model(pt.plant)
        for b, (pt, sc) in enumerate(zip(parts_list, scenarios)):
            plant, obs = pt.plant, pt.observer
            plant.reset()  # as the generic loop does before tick 0
            p = plant.p
            th1, th2, th3 = plant.th
            row = self.pp[b]
            row[P_KFORCE] = p.kf / (p.mu0 * p.A)
            row[P_TH1], row[P_TH2], row[P_TH3] = th1, th2, th3
            row[P_M], row[P_N], row[P_INVN] = p.m, p.N, 1.0 / p.N
            row[P_H], row[P_CLEAR] = plant.dt, p.clearance
            row[P_MUE] = p.unbalance_mass * p.unbalance_radius
            row[P_HAS_UNB] = 0.0 if p.unbalance_mass == 0 else 1.0
            row[P_UNB_MASS] = p.unbalance_mass
            self.ist[b] = (plant.k, plant.touchdowns, plant.contact_steps,
                           int(plant.in_contact))
            if self.ode:
                self.xode[b] = plant.x
                self.addr[b, A_MODEL] = self.addr[b, A_DATA] = 0
            else:
                m, d = plant.model, plant.data
                self.fs[b, S_PHI1], self.fs[b, S_PHI2] = plant.phi1, plant.phi2
                self.fs[b, S_FORCE] = plant.force
                jx = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "x1")
                js = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "spin")
                rotor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "rotor")
                self.jidx[b] = (m.jnt_qposadr[jx], m.jnt_dofadr[jx], m.jnt_qposadr[js],
                                m.jnt_dofadr[js], rotor, m.nq, m.nv, m.nbody, m.nu)
                self.addr[b] = (m._address, d._address, d.qpos.ctypes.data,
                                d.qvel.ctypes.data, d.qacc.ctypes.data,
                                d.qfrc_applied.ctypes.data, d.xfrc_applied.ctypes.data,
                                d.ctrl.ctypes.data)
            if obs is not None:
                self.nom_obs[b] = _nominal_row(obs.nominal)
            inner, index, threshold = _guard_of(pt.controller)
            q1, q2 = inner.gains
            c = self.cp[b]
            c[C_Q10], c[C_Q11], c[C_Q12], c[C_Q20] = q1[0], q1[1], q1[2], q2[0]
            c[C_R1], c[C_R2] = _constants(inner.reference)
            c[C_GUARD] = 0.0 if index is None else 1.0
            c[C_GUARD_INDEX] = 3 if index is None else index
            c[C_X4MIN] = 0.0 if threshold is None else threshold
            c[C_USE] = 1.0 if inner.use == "continuous" else 0.0
            c[C_FLUX] = 1.0 if type(inner.nominal) is AMBFluxModel else 0.0
            self.nom_ctrl[b] = _nominal_row(inner.nominal)
            self.lim_lo[b], self.lim_hi[b] = plant.input_low, plant.input_high
            if plant.state_bound is not None:
                self.bound[b] = plant.state_bound
            self.yref[b] = pt.reference(0.0)
            self.noisy[b] = np.asarray(sc.noise, dtype=float).size > 0
        self.step_fn = 0 if self.ode else base.mj_step_address()
        # sensor and actuator models: their own records, stacked (mjdob/kernels/perturb)
        self.has_sens, self.S = perturb.stacked_sensors(parts_list, 4, self.sub)
        self.has_act, self.A = perturb.stacked_actuators(parts_list, 2, self.sub)
        self._no_ucmd = np.zeros((self.B, 1, 2))   # u_cmd: with an actuator model only
        # drift of eq. (24)'s constants: schedules stacked, true parameter vectors
        self.has_drift, self.DR, self.target = perturb.stacked_drift(parts_list, DRIFT_FIELDS)
        self.PV = np.array([[getattr(pt.plant.p, f) for f in DRIFT_FIELDS]
                            for pt in parts_list], dtype=float)
        self._no_theta = np.zeros((self.B, 1, 0))
        self.RB = np.zeros((self.B, mjconst.WIDTH), dtype=np.int64)
        for b, pt in enumerate(parts_list):
            if getattr(pt.plant, "_own_model", False):
                pl = pt.plant
                self.RB[b] = mjconst.row_of(pl, [("body_mass", pl._rotor, 0),
                                                 ("body_mass", pl._unbalance, 0),
                                                 ("body_pos", pl._unbalance, 0)])
        self.set_const = mjconst.set_const_address(self.RB)

    def run(self, k0, k1, D, N, rec):
        D = np.ascontiguousarray(D, dtype=float)
        N = np.ascontiguousarray(N, dtype=float)
        a = rec.arrays
        base.parallel_members(
            run_members, self.B, self.ode, k0, k1, self.n_ticks - 1, self.sub, self.T,
            self.step_fn, D, N, self.noisy, rec.row_of, self.addr, self.jidx, self.pp,
            self.fs, self.ist, self.xode, self.O, self.has_obs,
            self.nom_obs, self.nom_ctrl, self.cp, self.lim_lo, self.lim_hi, self.bound,
            self.yref, self.z, self.w_hat, self.x_prev, self.fail_pre, self.y0, self.status,
            self.ticks, self.fail_x, self.fail_y, self.fail_u, a["t"], a["x"], a["y"],
            a["u"], a["saturated"], a["w"], a["w_hat"], a["z"], a["y_ref"], a["extra"],
            self.has_sens, self.S, perturb.sensor_draws(self.parts, k1 - k0, 4), self.has_act,
            self.A, a.get("u_cmd", self._no_ucmd), self.has_drift, self.DR, self.target,
            self.PV, a.get("theta", self._no_theta), self.RB, self.set_const)
        self._write_back()

    def _write_back(self) -> None:
        """The plants' Python state after the chunk (MjData already holds the rotor's)."""
        for b, pt in enumerate(self.parts):
            plant = pt.plant
            plant.k, plant.touchdowns, plant.contact_steps = (int(v) for v in self.ist[b, :3])
            plant.in_contact = bool(self.ist[b, I_IN_CONTACT])
            if self.ode:
                plant.x = tuple(float(v) for v in self.xode[b])
            else:
                plant.phi1, plant.phi2 = float(self.fs[b, S_PHI1]), float(self.fs[b, S_PHI2])
                plant.force = float(self.fs[b, S_FORCE])

    def failure_text(self, b) -> str:
        """The generic loop's text: its failing tick is replayed in Python (observer update,
        guarded controller, input and state checks) from the values the kernel saved."""
        from ..errors import PlantFailure
        from ..observers.base import NoEstimate
        from ..loop_parts import check_state as _check_state
        pt, k = self.parts[b], int(self.ticks[b])
        t = k * self.T
        obs, ctrl, kk, rho = pt.observer, pt.controller, self.k_obs, self.rho
        y, x = self.fail_y[b].copy(), self.fail_x[b].copy()
        pre = self.fail_pre[b]
        kr = kk * rho
        u_prev = pre[2 * kr + 4:2 * kr + 6].copy()
        with np.errstate(all="raise"):
            try:
                if obs is None:
                    est = NoEstimate(np.zeros(1))
                elif k == 0:
                    obs.reset(y, np.zeros(2))
                    est = obs.estimate()
                else:
                    obs.z = pre[:kr].reshape(kk, rho).copy()
                    obs.w_hat = pre[kr:2 * kr].reshape(kk, rho).copy()
                    obs.x_prev = pre[2 * kr:2 * kr + 4].copy()
                    obs.update(y, u_prev, self.T)
                    est = obs.estimate()
                ctrl.reset(0.0, y if k == 0 else self.y0[b].copy(), est)
                u_cmd = np.asarray(ctrl.step(t, y, est).u, dtype=float)
                if not math.isfinite(float(u_cmd.sum())):
                    raise PlantFailure(f"controller returned a non-finite input {u_cmd} at "
                                       f"t = {t:.6g} s")
                _check_state(x, pt.plant, t)
            except (PlantFailure, FloatingPointError, np.linalg.LinAlgError) as err:
                return f"{type(err).__name__}: {err}"
        return self._kernel_text(b, t)

    def _kernel_text(self, b, t) -> str:
        """Fallback (the replay did not fail): the kernel's own reason."""
        code = int(self.status[b])
        if code == base.NOT_FINITE_INPUT:
            return (f"PlantFailure: controller returned a non-finite input "
                    f"{self.fail_u[b]} at t = {t:.6g} s")
        if code == base.PLANT_FAILURE:
            return f"PlantFailure: controller (25): x4 = {self.fail_y[b, 3]:.3g} Wb at " \
                   f"t = {t:.6g} s has reached the singularity x4 = 0"
        if code == base.NOT_FINITE_STATE:
            return f"PlantFailure: plant state is not finite at t = {t:.6g} s"
        return f"PlantFailure: diverged: state {self.fail_x[b]} beyond the plant's " \
               f"validity bound at t = {t:.6g} s"

    def close(self) -> None:
        """The plants belong to the caller; a member's own model copy gets its built rotor
        and unbalance back (the kernel drifted them there; plant.p holds the built
        values)."""
        for pt in self.parts:
            pl = pt.plant
            if getattr(pl, "_own_model", False):
                pl.model.body_mass[pl._rotor] = pl.p.m - pl.p.unbalance_mass
                pl.model.body_mass[pl._unbalance] = pl.p.unbalance_mass
                pl.model.body_pos[pl._unbalance, 0] = pl.p.unbalance_radius
                drift.refresh_constants(pl)
