"""Compiled closed loop of the one-zone HVAC (paper Sec. 4.1): plant (21) by RK4 per
physics step, ESO (22)-(23) of any order, feedback linearization (18) on y = x2, quintic
reference, supply flow limited to [0, u_max].

Every member of a group carries its own numbers (true and nominal parameters, observer
and controller gains, reference, initial states, estimate use); the kernel repeats the
generic loop of :mod:`mjdob.sim` tick for tick, with the same floating-point operations
in the same order as the Python classes. The one difference is summation order: the
Python ESO's matrix-vector products and the gain dot product of (18) go through BLAS,
which may sum (and fuse) differently in the last bit; the kernel sums left to right.
With those summed left to right in Python too, the two loops give the same bits
(tests/test_kernel_hvac.py checks it). A high-order ESO with fast poles is so
ill-conditioned that these last-bit differences grow far beyond 1e-9 relative.

Per tick k of a member (t_k = k T)::

    y_k = x1 + noise
    k = 0: x_hat = x_hat0, y_prev = y_0      k > 0: ESO step with u_{k-1}   (22)-(23)
    u_cmd = flat_input(y_k, x_hat, v(r(t_k)))                                (18)
    u_k = clip(u_cmd, 0, u_max); check the state; record row k
    substeps RK4 steps of (21) with u_k and the disturbance of each physics step

A non-finite input stops a member with the state before that tick kept, so that
:meth:`Group.failure_text` can replay the tick in Python and give the generic loop's
words (which are mostly a FloatingPointError raised inside the ESO or the flatness map).
"""
from __future__ import annotations

import math

import numpy as np

from ..observers import eso_tick
from . import base, observe, perturb
from .jitcache import jit

_delay_bias, _sample = perturb.sensor_delay_bias, perturb.sensor_sample
_store, _wants, _command = perturb.sensor_store, perturb.sensor_wants, perturb.actuator_command
_drift_values = perturb.drift_values
#: the true parameters that may drift (HVACParams.DRIFTING), the kernel's order
DRIFT_FIELDS = ("cp", "C1", "C2", "R", "Ro")

# ---- packed per-member numbers: column indices ----------------------------------------
# true plant (21), combined as plants.hvac.rhs / HVACPlant.step combine them; limits; bound
P_CP_C1, P_C1R, P_C1RO, P_C2R, P_TS, P_TO, P_H, P_LO, P_HI, P_B1, P_B2 = range(11)
N_PLANT = 11
# nominal model: the ESO's g(y, u) of (22) and the flatness maps of (18); gains q0, q1;
# use of the load estimate (1: continuous, 0: none); the design's input gain of (18)
# (HVACFlatnessParams.gain_scale, min_dT)
M_CP_C1, M_C1R, M_C1RO, M_C2R, M_TS, M_TO, M_G_B, M_Q0, M_Q1, M_USE, M_KAPPA, M_MIN_DT = \
    range(12)
N_MODEL = 12
# quintic reference: duration, end, then the coefficients of r, r', r'' (6 + 5 + 4)
R_DUR, R_END, R_C0, R_C1, R_C2 = 0, 1, 2, 8, 13
N_REF = 17

OK, NOT_FINITE_STATE, STATE_BOUND, NOT_FINITE_INPUT = (base.OK, base.NOT_FINITE_STATE,
                                                     base.STATE_BOUND, base.NOT_FINITE_INPUT)
#: members whose ticks are interleaved in one loop (see run_members)
BLOCK = 4

# The functions below take the packed (B, ...) arrays and the member index b (not row
# views): they are small and inlined, and a row view per call would cost a reference count.


# ---- plant: eq. (21), RK4 over one physics step with u and w held -----------------------
@jit
def hvac_rhs1(P, b, x1, x2, u, w):
    """dx1/dt of eq. (21), as plants.hvac.rhs evaluates it."""
    return (P[b, P_CP_C1] * (P[b, P_TS] - x1) * u + (x2 - x1) / P[b, P_C1R]
            + (P[b, P_TO] - x1) / P[b, P_C1RO] + w)


@jit
def hvac_rhs2(P, b, x1, x2):
    """dx2/dt of eq. (21)."""
    return (x1 - x2) / P[b, P_C2R]


@jit
def plant_rk4_step(P, b, x1, x2, u, w):
    """(x1, x2) after one classical RK4 step of eq. (21) of length h (HVACPlant.step)."""
    h = P[b, P_H]
    a1, a2 = hvac_rhs1(P, b, x1, x2, u, w), hvac_rhs2(P, b, x1, x2)
    s1, s2 = x1 + 0.5 * h * a1, x2 + 0.5 * h * a2
    b1, b2 = hvac_rhs1(P, b, s1, s2, u, w), hvac_rhs2(P, b, s1, s2)
    s1, s2 = x1 + 0.5 * h * b1, x2 + 0.5 * h * b2
    c1, c2 = hvac_rhs1(P, b, s1, s2, u, w), hvac_rhs2(P, b, s1, s2)
    s1, s2 = x1 + h * c1, x2 + h * c2
    d1, d2 = hvac_rhs1(P, b, s1, s2, u, w), hvac_rhs2(P, b, s1, s2)
    return (x1 + h / 6 * (a1 + 2 * b1 + 2 * c1 + d1),
            x2 + h / 6 * (a2 + 2 * b2 + 2 * c2 + d2))


# ---- observer: ESO (23) on the extended system (22), exact discrete step ---------------
@jit
def drift_step(DR, target, b, t, pv, rel, vals, P):
    """Member b's drifting true parameters at time t (drift.drift_values) into its
    parameter vector ``pv`` (DRIFT_FIELDS order) and its packed row (as _pack_plant)."""
    _drift_values(DR.param[b], DR.shape[b], DR.start[b], DR.amount[b], DR.duration[b],
                  DR.period[b], DR.base[b], t, rel, vals)
    for i in range(vals.shape[0]):
        if target[b, i] >= 0:
            pv[target[b, i]] = vals[i]
    P[b, P_CP_C1], P[b, P_C1R], P[b, P_C1RO] = pv[0] / pv[1], pv[1] * pv[3], pv[1] * pv[4]
    P[b, P_C2R] = pv[2] * pv[3]


@jit
def eso_g0(M, b, y, u):
    """First row of g(y, u) of (22), a (Ts - y) u + To / (C1 Ro); the other rows are zero."""
    return M[b, M_CP_C1] * (M[b, M_TS] - y) * u + M[b, M_G_B]


@jit
def eso_update_order1(M, Phi, Gamma, L, b, xh, xn, m, y_mid, u):
    """ESO.update for the paper's (22), x_hat = (x1, x2, w): xn[m] = Phi x_hat +
    Gamma (g(y_mid, u) + L y_mid), written out for N = 3 (the general loop below is
    several times slower for so small a matrix)."""
    v0 = eso_g0(M, b, y_mid, u) + L[b, 0] * y_mid
    v1 = L[b, 1] * y_mid
    v2 = L[b, 2] * y_mid
    a0, a1, a2 = xh[b, 0], xh[b, 1], xh[b, 2]
    for i in range(3):
        xn[m, i] = ((Phi[b, i, 0] * a0 + Phi[b, i, 1] * a1 + Phi[b, i, 2] * a2)
                    + (Gamma[b, i, 0] * v0 + Gamma[b, i, 1] * v1 + Gamma[b, i, 2] * v2))


@jit
def eso_update(M, Phi, Gamma, L, b, xh, vec, xn, m, y_mid, u):
    """ESO.update for any order, x_hat = (x1, x2, w, w', ...): (23) advanced exactly over
    one period with u held and y at the midpoint of the last two samples,
    xn[m] = Phi x_hat + Gamma (g(y_mid, u) + L y_mid); ``vec[m]`` is scratch."""
    N = xh.shape[1]
    for i in range(N):
        vec[m, i] = L[b, i] * y_mid
    vec[m, 0] = eso_g0(M, b, y_mid, u) + vec[m, 0]
    for i in range(N):
        acc = 0.0
        for j in range(N):
            acc += Phi[b, i, j] * xh[b, j]
        gam = 0.0
        for j in range(N):
            gam += Gamma[b, i, j] * vec[m, j]
        xn[m, i] = acc + gam


# ---- reference: rest-to-rest quintic (references.Quintic) ------------------------------
@jit
def horner(c, b, lo, hi, s):
    """sum c[b, lo + j] s^j, highest power first (references._horner)."""
    acc = 0.0
    for j in range(hi - 1, lo - 1, -1):
        acc = acc * s + c[b, j]
    return acc


@jit
def quintic_r(Rf, b, t):
    """(r, r', r'') at t: the quintic on [0, duration), then held at ``end``."""
    if t >= Rf[b, R_DUR]:
        return Rf[b, R_END], 0.0, 0.0
    s = max(t, 0.0)
    return (horner(Rf, b, R_C0, R_C1, s), horner(Rf, b, R_C1, R_C2, s),
            horner(Rf, b, R_C2, N_REF, s))


# ---- controller: feedback linearization (18) on y = x2 ---------------------------------
@jit
def flatness_input(M, b, r0, r1, r2, y1, x2_hat, w_hat):
    """u_cmd of eq. (18): state (y, x2_hat), flat outputs (x2, x2'), v = r'' - q0 (x2 - r)
    - q1 (x2' - r'), then (21) solved for u (HVACModel.flat_input, with its small-gain
    guard, and the design's gain of HVACModel.input_gain); ``w_hat`` is the load estimate
    (0 when the estimate is not used)."""
    x1, x2 = y1, x2_hat
    dy = (x1 - x2) / M[b, M_C2R]
    v = r2 - (M[b, M_Q0] * (x2 - r0) + M[b, M_Q1] * (dy - r1))
    dx1 = M[b, M_C2R] * v + dy
    rest = (x2 - x1) / M[b, M_C1R] + (M[b, M_TO] - x1) / M[b, M_C1RO] + w_hat
    d = M[b, M_TS] - x1
    if M[b, M_MIN_DT] > 0.0:
        d = min(d, -M[b, M_MIN_DT])
    gain = M[b, M_CP_C1] * d
    if M[b, M_KAPPA] != 1.0:
        gain = gain * M[b, M_KAPPA]
    if abs(gain) < 1e-9:
        gain = -1e-9
    return (dx1 - rest) / gain


# ---- the loop over members and ticks ---------------------------------------------------
@jit
def run_members(lo, hi, k0, k1, n_ticks, T, sub, D, Nz, row_of,
                P, M, Rf, Phi, Gamma, L, xh0,
                x, xh, y_prev, u_prev, status, ticks, fail_t, fail_v,
                r_t, r_x, r_y, r_u, r_sat, r_w, r_what, r_xhat, r_z, r_yref,
                has_sens, S, SD, has_act, A, r_ucmd, has_drift, DR, target, PV, r_theta,
                form, B1, EL, Lc, Cm):
    """Ticks k0 <= k < k1 of members lo <= b < hi that are still running (sim._loop).

    The running members go BLOCK at a time, tick by tick: first each member's
    measurement, observer, controller, checks and row, then each member's physics. A
    member's tick is one long chain of dependent operations (RK4's divisions above all);
    side by side, the processor overlaps the chains of a block's members (about twice
    the throughput of one member at a time). Each member's operations are those of its
    own run, whatever the block. ``S``, ``A``: the members' SensorArrays and
    ActuatorArrays (mjdob/sensors, actuators), ``SD`` the sensor's uniforms; ``DR`` the
    drift schedules (mjdob/drift), ``target`` where each drifting parameter goes in ``PV``,
    the members' true parameters in DRIFT_FIELDS order. ``form``: each member's ESO form
    (observers/eso_tick), with its ``B1``, gains ``EL`` (N, 1), ``Lc`` and ``Cm``."""
    N = xh.shape[1]
    g0, g1, gm, v, xp = np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N)
    e, ypa, ya = np.empty(1), np.empty(1), np.empty(1)
    rel, vals = np.empty(DR.base.shape[1]), np.empty(DR.base.shape[1])
    x1s = np.empty((BLOCK, 1))                   # sensor: true output, sample, per member
    ys = np.empty((BLOCK, 1))
    uc = np.empty((BLOCK, 1))                    # actuator: the command
    vec = np.empty((BLOCK, N))
    xn = np.empty((BLOCK, N))                    # the new estimate, per member of a block
    run = np.array([b for b in range(lo, hi) if status[b] == OK], dtype=np.int64)
    for s0 in range(0, len(run), BLOCK):
        block = run[s0:s0 + BLOCK]
        alive = np.ones(len(block), dtype=np.bool_)
        n_alive = len(block)
        for k in range(k0, k1):
            j = k - k0
            t = k * T
            for m in range(len(block)):              # measure, observe, control, record
                if not alive[m]:
                    continue
                b = block[m]
                u, yp = u_prev[b], y_prev[b]         # input held since the last tick, y_{k-1}
                if has_sens:                         # delay, bias; noise; the rest
                    x1s[m, 0] = x[b, 0]
                    _delay_bias(S.steps[b], S.buf[b], S.bias[b], S.flags[b], k * sub, x1s[m],
                                ys[m])
                    ys[m, 0] = ys[m, 0] + Nz[b, j, 0]
                    _sample(S.outlier_prob[b], S.outlier_size[b], S.quantum[b], S.dropout[b],
                            S.flags[b], S.last[b], SD[b, j], k, ys[m])
                    y = ys[m, 0]
                else:
                    y = x[b, 0] + Nz[b, j, 0]        # measure x1, add sensor noise
                # observer (23): reset at k = 0, else one step with the last applied input;
                # the new estimate xn[m] replaces x_hat once the input is known to be finite
                if k == 0:
                    for i in range(N):
                        xn[m, i] = xh0[b, i]
                elif form[b] != eso_tick.MIDPOINT:     # the other forms (eso_tick)
                    g0[0] = eso_g0(M, b, yp, u)
                    g1[0] = eso_g0(M, b, y, u)
                    gm[0] = eso_g0(M, b, 0.5 * (yp + y), u)
                    ypa[0], ya[0] = yp, y
                    observe.eso_step(form[b], Phi[b], Gamma[b], B1[b], EL[b], Lc[b], Cm[b],
                                     xh[b], g0, g1, gm, ypa, ya, v, xp, e, xn[m])
                elif N == 3:
                    eso_update_order1(M, Phi, Gamma, L, b, xh, xn, m, 0.5 * (yp + y), u)
                else:
                    eso_update(M, Phi, Gamma, L, b, xh, vec, xn, m, 0.5 * (yp + y), u)
                w_use = xn[m, 2] if M[b, M_USE] != 0.0 else 0.0
                r0, r1, r2 = quintic_r(Rf, b, t)
                u_cmd = flatness_input(M, b, r0, r1, r2, y, xn[m, 1], w_use)   # (18)
                if not math.isfinite(u_cmd):
                    # x_hat, y_prev, u_prev stay those before this tick: failure_text
                    # replays the tick from them
                    status[b], ticks[b], fail_t[b] = NOT_FINITE_INPUT, k, t
                    fail_v[b, 0], fail_v[b, 1] = u_cmd, y
                    alive[m] = False
                    n_alive -= 1
                    continue
                for i in range(N):
                    xh[b, i] = xn[m, i]
                y_prev[b] = y
                lo_u, hi_u = P[b, P_LO], P[b, P_HI]
                u = min(max(u_cmd, lo_u), hi_u)
                u_prev[b] = u                        # the command: what the observer gets
                if has_act:                          # range, rate, delay
                    uc[m, 0] = u
                    _command(A.low[b], A.high[b], A.step[b], A.back[b], A.hist[b], A.r[b],
                             A.applied[b], A.saturated[b], A.delayed[b], k, uc[m])
                x1, x2 = x[b, 0], x[b, 1]
                code = OK                            # the state check of sim._check_state
                if not math.isfinite(x1 + x2):
                    code = NOT_FINITE_STATE
                elif abs(x1) > P[b, P_B1] or abs(x2) > P[b, P_B2]:
                    code = STATE_BOUND
                if code != OK:
                    status[b], ticks[b], fail_t[b] = code, k, t
                    fail_v[b, 0], fail_v[b, 1] = x1, x2
                    alive[m] = False
                    n_alive -= 1
                    continue
                r = row_of[k]
                if r >= 0:                           # record row of tick k
                    r_t[b, r] = t
                    if has_drift:                    # theta over the tick's first step
                        drift_step(DR, target, b, k * sub * P[b, P_H], PV[b], rel, vals, P)
                        for i in range(r_theta.shape[2]):
                            r_theta[b, r, i] = vals[i]
                    r_x[b, r, 0], r_x[b, r, 1] = x1, x2
                    r_y[b, r, 0] = y
                    r_u[b, r, 0] = A.applied[b, 0, 0] if has_act else u
                    r_sat[b, r, 0] = (u != u_cmd) or (u <= lo_u) or (u >= hi_u) or \
                        (has_act and A.saturated[b, 0])
                    if has_act:                      # u: applied; u_cmd: the command
                        r_ucmd[b, r, 0] = u
                    r_w[b, r, 0] = D[b, j * sub, 0]  # load over the tick's first step
                    for i in range(N - 2):
                        r_what[b, r, i] = xn[m, 2 + i]
                    r_xhat[b, r, 0], r_xhat[b, r, 1] = xn[m, 0], xn[m, 1]
                    r_z[b, r, 0] = x2
                    r_yref[b, r, 0] = r0
                ticks[b] = k + 1
            if k == n_ticks - 1:                     # nothing after the last tick
                break
            for m in range(len(block)):              # physics, u and w held (21)
                if alive[m]:
                    b = block[m]
                    x1, x2, u = x[b, 0], x[b, 1], u_prev[b]
                    for s in range(sub):
                        if has_drift:                # the drift of physics step n
                            drift_step(DR, target, b, (k * sub + s) * P[b, P_H], PV[b], rel,
                                       vals, P)
                        us = A.applied[b, s, 0] if has_act else u
                        x1, x2 = plant_rk4_step(P, b, x1, x2, us, D[b, j * sub + s, 0])
                        if has_sens and _wants(S.want[b], S.buf[b], k * sub + s + 1):
                            x1s[m, 0] = x1               # a delayed channel's step
                            _store(S.buf[b], k * sub + s + 1, x1s[m])
                    x[b, 0], x[b, 1] = x1, x2
            if n_alive == 0:
                break


# ---- protocol ---------------------------------------------------------------------------
def _components():
    from ..controllers.flatness import FeedbackLinearization
    from ..controllers.hvac_flatness import HVACFlatness
    from ..observers.eso import ESO
    from ..plants import hvac
    from ..references import Quintic
    return hvac, ESO, (FeedbackLinearization, HVACFlatness), Quintic


def supports(parts, scenario) -> bool:
    """Whether the kernel implements every component of this run (see :func:`unsupported`)."""
    return unsupported(parts, scenario) is None


def unsupported(parts, scenario) -> str | None:
    """Why the kernel cannot run this (None: it can). It runs HVACPlant + HVACModel + ESO
    (any order, every form and hold) + the HVAC flatness controller + Quintic, and any
    sensor and actuator model (mjdob/sensors, actuators)."""
    hvac, ESO, FL, Quintic = _components()
    obs, ctrl = parts.observer, parts.controller
    reason = perturb.live_unsupported(getattr(parts, "live", None), DRIFT_FIELDS, "")
    if reason is not None:
        return reason
    for have, want, what in ((parts.plant, hvac.HVACPlant, "plant"),
                             (parts.nominal, hvac.HVACModel, "model"), (obs, ESO, "observer"),
                             (ctrl, FL, "controller"), (parts.reference, Quintic, "reference")):
        if type(have) not in (want if isinstance(want, tuple) else (want,)):
            return f"the {what} {type(have).__name__}"
    if (getattr(obs, "form", None), getattr(obs, "hold", None)) not in eso_tick.KINDS:
        return f"observer.form {obs.form!r} / hold {obs.hold!r}"
    if len(parts.plant.extra_signals()) or np.asarray(scenario.noise).size not in (0, 1):
        return "extra plant signals or a noise of another size"
    s = obs.sys
    if (s.n, s.rho) != (2, 1) or s.A.shape != (2 + s.order, 2 + s.order):
        return "an ESO of another shape"
    if not (ctrl.state_from is hvac._state_from and ctrl.nominal is parts.nominal
            and ctrl.reference is parts.reference and ctrl.orders == [2]
            and ctrl.use in ("none", "continuous")):
        return f"the controller's configuration (use {ctrl.use!r})"
    return None


def group_key(scenario) -> tuple:
    return ()  # every number is per member


def _pack_plant(plant) -> np.ndarray:
    p = plant.p
    row = np.empty(N_PLANT)
    row[P_CP_C1], row[P_C1R], row[P_C1RO] = p.cp / p.C1, p.C1 * p.R, p.C1 * p.Ro
    row[P_C2R] = p.C2 * p.R
    row[P_TS], row[P_TO], row[P_H] = p.Ts, p.To, plant.dt
    row[P_LO], row[P_HI] = plant.input_low[0], plant.input_high[0]
    row[P_B1], row[P_B2] = plant.state_bound
    return row


def _pack_model(nominal, ctrl) -> np.ndarray:
    p = nominal.p
    row = np.empty(N_MODEL)
    row[M_CP_C1], row[M_C1R], row[M_C1RO] = p.cp / p.C1, p.C1 * p.R, p.C1 * p.Ro
    row[M_C2R] = p.C2 * p.R
    row[M_TS], row[M_TO], row[M_G_B] = p.Ts, p.To, p.To / (p.C1 * p.Ro)
    row[M_Q0], row[M_Q1] = ctrl.gains[0]
    row[M_USE] = 1.0 if ctrl.use == "continuous" else 0.0
    # HVACFlatness's design gain; the paper's map (FeedbackLinearization): 1, 0 K
    row[M_KAPPA] = getattr(ctrl, "gain_scale", 1.0)
    row[M_MIN_DT] = getattr(ctrl, "min_dT", 0.0)
    return row


def _pack_reference(ref) -> np.ndarray:
    row = np.empty(N_REF)
    row[R_DUR], row[R_END] = ref.duration, ref.end
    row[R_C0:R_C1], row[R_C1:R_C2], row[R_C2:N_REF] = ref._dc[0], ref._dc[1], ref._dc[2]
    return row


def _discretize_all(observers, T) -> None:
    """Each ESO's own discretization for period T (ESO._discretize, a matrix exponential),
    computed once per distinct A - LC: members that differ only in the true plant share it."""
    done = {}
    for obs in observers:
        if obs.form != "predictive" or obs.hold != "midpoint":
            obs.discretize(T)     # Phi, Gamma (B0), B1, Lc of its own form
            continue
        if obs._T == T:
            continue
        key = (obs.ALC.shape, obs.ALC.tobytes())
        if key in done:
            obs.Phi, obs.Gamma, obs._T = done[key]
        else:
            obs._discretize(T)
            done[key] = (obs.Phi, obs.Gamma, T)


class Group:
    """Members of one group: packed numbers and running state (see :mod:`.base`)."""

    def __init__(self, parts_list, scenarios):
        sc0 = scenarios[0]
        B = len(parts_list)
        self.parts, self.scenarios = parts_list, scenarios
        self.T, self.sub, self.n_ticks = sc0.dt_control, sc0.substeps, sc0.n_ticks + 1
        self.P = np.stack([_pack_plant(pt.plant) for pt in parts_list])
        self.M = np.stack([_pack_model(pt.nominal, pt.controller) for pt in parts_list])
        self.R = np.stack([_pack_reference(pt.reference) for pt in parts_list])
        _discretize_all([pt.observer for pt in parts_list], self.T)
        self.Phi = np.stack([pt.observer.Phi for pt in parts_list])
        self.Gamma = np.stack([pt.observer.Gamma for pt in parts_list])
        self.L = np.stack([pt.observer.L[:, 0] for pt in parts_list])
        self.xh0 = np.stack([pt.observer.x0 for pt in parts_list]).astype(float)
        self._pack_forms([pt.observer for pt in parts_list])
        self.x = np.array([pt.plant.p.x0 for pt in parts_list], dtype=float).reshape(B, 2)
        self.xh = self.xh0.copy()
        self.y_prev = np.zeros(B)
        self.u_prev = np.zeros(B)
        self.status = np.zeros(B, dtype=np.int64)
        self.ticks = np.zeros(B, dtype=np.int64)
        self.fail_t = np.zeros(B)
        self.fail_v = np.zeros((B, 2))
        # sensor and actuator models: their own records, stacked (mjdob/kernels/perturb)
        self.has_sens, self.S = perturb.stacked_sensors(parts_list, 1, self.sub)
        self.has_act, self.A = perturb.stacked_actuators(parts_list, 1, self.sub)
        self._no_ucmd = np.zeros((B, 1, 1))   # u_cmd: recorded with an actuator model only
        # drift: schedules stacked, true parameter vectors (mjdob/kernels/perturb)
        self.has_drift, self.DR, self.target = perturb.stacked_drift(parts_list, DRIFT_FIELDS)
        self.PV = np.array([[getattr(pt.plant.p, f) for f in DRIFT_FIELDS]
                            for pt in parts_list], dtype=float)
        self._no_theta = np.zeros((B, 1, 0))

    def run(self, k0, k1, D, N, rec):
        D = np.ascontiguousarray(D, dtype=float)
        N = np.ascontiguousarray(N, dtype=float)
        a = rec.arrays
        base.parallel_members(
            run_members, len(self.status), k0, k1, self.n_ticks, self.T, self.sub, D, N,
            rec.row_of, self.P, self.M, self.R, self.Phi, self.Gamma, self.L, self.xh0,
            self.x, self.xh, self.y_prev, self.u_prev, self.status, self.ticks,
            self.fail_t, self.fail_v, a["t"], a["x"], a["y"], a["u"], a["saturated"],
            a["w"], a["w_hat"], a["x_hat"], a["z"], a["y_ref"],
            self.has_sens, self.S, perturb.sensor_draws(self.parts, k1 - k0, 1), self.has_act,
            self.A, a.get("u_cmd", self._no_ucmd), self.has_drift, self.DR, self.target,
            self.PV, a.get("theta", self._no_theta), self.form, self.B1, self.EL, self.Lc,
            self.Cm)

    def _pack_forms(self, observers) -> None:
        """Each member's ESO form (observers/eso_tick.KINDS) and the matrices it needs."""
        B, N = len(observers), self.Phi.shape[1]
        self.form = np.array([eso_tick.KINDS[(o.form, o.hold)] for o in observers],
                             dtype=np.int64)
        self.B1, self.Lc = np.zeros((B, N, N)), np.zeros((B, N, 1))
        self.EL = np.ascontiguousarray(self.L.reshape(B, N, 1))
        self.Cm = np.stack([np.asarray(o.sys.C, float).reshape(1, N) for o in observers])
        for b, o in enumerate(observers):
            if getattr(o, "B1", None) is not None and o.hold == "foh":
                self.B1[b] = o.B1
            if o.form == "current":
                self.Lc[b] = np.asarray(o.Lc, float).reshape(N, 1)

    def failure_text(self, b) -> str:
        code, t = int(self.status[b]), float(self.fail_t[b])
        plant = self.parts[b].plant
        if code == base.NOT_FINITE_STATE:
            return f"PlantFailure: plant state is not finite at t = {t:.6g} s"
        if code == base.STATE_BOUND:  # as sim._check_state words it
            x, bound, sig = self.fail_v[b], plant.state_bound, plant.state_signals
            i = int(np.argmax(np.abs(x) / bound))
            return (f"PlantFailure: diverged: |{sig.labels[i]}| = {abs(x[i]):.4g} "
                    f"{sig.units[i]} exceeds the plant's validity bound {bound[i]:.4g} at "
                    f"t = {t:.6g} s")
        if code == base.NOT_FINITE_INPUT:
            return self._replay_tick(b, t)
        return ""

    def _replay_tick(self, b, t) -> str:
        """The failing tick's observer and controller once more, in Python and under the
        generic loop's ``np.errstate(all="raise")``, from the state before that tick (the
        kernel keeps it): the generic loop mostly stops such a tick with a
        FloatingPointError (an overflow in the flatness map, a NaN made in the ESO), and
        this gives its exact words; otherwise the non-finite input as sim._loop says it."""
        from ..errors import PlantFailure
        from ..loop_parts import observe as _observe
        pt, k = self.parts[b], int(self.ticks[b])
        obs, ctrl = pt.observer, pt.controller
        y = np.array([self.fail_v[b, 1]])
        u_cmd = self.fail_v[b, :1].copy()
        try:
            with np.errstate(all="raise"):
                if k > 0:
                    obs.reset(np.array([self.y_prev[b]]), None)
                    obs.x_hat = self.xh[b].copy()
                est = _observe(obs, k, y, np.array([self.u_prev[b]]), self.T, 1)
                if k == 0:
                    ctrl.reset(t, y, est)
                out = np.asarray(ctrl.step(t, y, est).u, dtype=float)
                if not np.isfinite(out).all():
                    u_cmd = out
        except (PlantFailure, FloatingPointError, np.linalg.LinAlgError) as err:
            return f"{type(err).__name__}: {err}"
        return (f"PlantFailure: controller returned a non-finite input {u_cmd} at "
                f"t = {t:.6g} s")

    def close(self):
        pass
