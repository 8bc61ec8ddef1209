"""The composed compiled loop: one closed loop for every plant kind that declares its
ticks (``PlantKind.compiled``, :mod:`mjdob.plants.compiled`), so that a plant gets
compiled runs without a kernel of its own.

Per tick k of a member (t_k = k T), as the generic loop of :mod:`mjdob.sim`::

    sense    y = outputs(x) -> sensor delay, bias; + noise; outliers, quantum, dropout
    observe  k = 0: BDO start; else the BDO tick (4) with u_{k-1} and the nominal drift
             at the last and this measurement                      (observers/bdo_tick)
    control  x_n = state_from(y); Y = flat_outputs(x_n); R = reference(t_k)
             v = (18) (controllers/fl_tick); u_cmd = flat_input(x_n, v)
    actuate  u = clip(u_cmd, plant limits) -> actuator range, rate, delay (actuators)
    check    the state (finite, the plant's bound); record row k
    plant    substeps physics steps: step(x, applied u, d); a delayed sensor's samples

The plant's step, outputs and applied disturbance (truth, over the true record) and the
nominal drift, ``state_from`` and flat maps (belief, over the nominal record) and the
reference are called through function numbers (:mod:`.cfuncs`): the loop's own machine
code is the same for every plant and is cached on disk once; only the wrappers compile
per process. The BDO, eq. (18), sensor and actuator ticks are the components' own
functions (observers/bdo_tick, controllers/fl_tick, sensors, actuators), jitted.

Where the composed loop cannot run a configuration, :func:`unsupported` says why in one
line and the run takes the generic loop (``engine`` "numpy" in its summary.json); runs
here record ``engine = "composed"``.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..controllers import fl_tick
from . import base, cfuncs, observe, perturb
from .jitcache import jit

ENGINE = "composed"
OK, NOT_FINITE_STATE, STATE_BOUND, NOT_FINITE_INPUT, PLANT_FAILURE = (
    base.OK, base.NOT_FINITE_STATE, base.STATE_BOUND, base.NOT_FINITE_INPUT,
    base.PLANT_FAILURE)
#: the function numbers' columns in ``F`` (one row per member)
F_STEP, F_OUTPUTS, F_APPLIED, F_DRIFT, F_STATE, F_FLAT_OUT, F_FLAT_IN, F_REF = range(8)
F_CSTART, F_CSTEP = 8, 9     # a user's CompiledController (controllers/compiled.py)
F_EXT = 10                   # g(y, u) of the extended system (22), for the ESO
F_OSTART, F_OSTEP = 11, 12   # a user's CompiledObserver (observers/compiled.py)
N_FN = 13

_call, _call10 = cfuncs.call5, cfuncs.call10
_delay_bias, _sample = perturb.sensor_delay_bias, perturb.sensor_sample
_store, _wants, _command = perturb.sensor_store, perturb.sensor_wants, perturb.actuator_command
fl_virtual = jit(fl_tick.fl_virtual)
_drift_values = perturb.drift_values


@jit
def drift_step(DR, target, b, t, tp, rel, vals):
    """Member b's drifting true parameters at time t (drift.drift_values) into ``vals``
    and into its true record ``tp`` at ``target[b]`` (TruthTicks.fields' indices): what
    the generic loop's ``set_true_params(p(t_n))`` does before physics step n."""
    _drift_values(DR.param[b], DR.shape[b], DR.start[b], DR.amount[b], DR.duration[b],
                  DR.period[b], DR.base[b], t, rel, vals)
    for i in range(vals.shape[0]):
        if target[b, i] >= 0:
            tp[target[b, i]] = vals[i]


@jit
def _bad_state(x, bound):
    """OK, NOT_FINITE_STATE or STATE_BOUND for the state x (sim's check_state)."""
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i]
    if not math.isfinite(s):
        return NOT_FINITE_STATE
    for i in range(x.shape[0]):
        if abs(x[i]) > bound[i]:
            return STATE_BOUND
    return OK


@jit
def run_members(lo, hi, k0, k1, n_ticks, T, h, sub, D, Nz, row_of, F, TP, x, NP, RP,
                Q, orders, use, user, CP, CS, O, Z, W, XP, eso, E, XH, YP, lo_u, hi_u,
                bound, u_prev, status, ticks,
                fail_t, fail_v, r_t, r_x, r_y, r_u, r_sat, r_w, r_what, r_xhat, r_z, r_yref,
                has_sens, S, SD, has_act, A, r_ucmd, uobs, UP, US, UW, UX,
                has_drift, DR, target, r_theta):
    """Ticks k0 <= k < k1 of members lo <= b < hi still running (the module's tick).

    ``F`` (B, N_FN) the members' function numbers; ``TP`` true records, ``x`` true states;
    ``NP`` nominal records, ``RP`` reference records; ``Q`` (B, n_out, r_max), ``orders``
    (B, n_out), ``use`` (B,) eq. (18)'s gains and estimate use; ``user`` (B,) whether a
    member's controller is a user's function pair instead, ``CP``, ``CS`` its params and
    state; ``O`` the BDOArrays,
    ``Z``, ``W`` (B, k, rho) its state and estimates, ``XP`` (B, n) its last measurement;
    ``eso`` (B,) whether a member's observer is the ESO (23) instead, ``E`` its
    ESOArrays, ``XH`` (B, N) its estimate (x, w, w', ...), ``YP`` (B, p) its last sample;
    ``S``, ``SD``, ``A`` the sensor, its uniforms, the actuator (mjdob/kernels/perturb);
    ``uobs`` (B,) whether a member's observer is a user's function pair, ``UP``, ``US``,
    ``UW``, ``UX`` its params, state, estimates (k rho) and state estimate; ``DR`` the
    drift schedules (mjdob/drift), ``target`` where each drifting parameter sits in the
    true record ``TP`` (TruthTicks.fields), ``r_theta`` the recorded drifting values.
    A failure stores its code, tick and values in ``status``, ``fail_t``, ``fail_v``."""
    n, m = x.shape[1], u_prev.shape[1]
    p, nz, rho = r_y.shape[2], r_z.shape[2], r_w.shape[2]
    kk, n_out, r_max = W.shape[1], Q.shape[1], Q.shape[2]
    nd, n_w, nx, N = D.shape[2], r_what.shape[2], r_xhat.shape[2], XH.shape[1]
    g0, g1, gm, ev, ep, xn = np.empty(N), np.empty(N), np.empty(N), np.empty(N), \
        np.empty(N), np.empty(N)
    ee, ym = np.empty(p), np.empty(p)
    y_true, y, z = np.empty(p), np.empty(p), np.empty(nz)
    f0, f1, s_n, s_rho, s_k = np.empty(n), np.empty(n), np.empty(n), np.empty(rho), \
        np.empty((kk, rho))
    w_raw, w_use, xs, xh = np.empty(n_w), np.empty(n_w), np.empty(n), np.empty(1)
    Y, R, v = np.empty(n_out * r_max), np.empty((r_max + 1) * n_out), np.empty(n_out)
    u_cmd, u, c_step, c_t = np.empty(m), np.empty(m), np.empty(1 + m), np.empty(1)
    d, w_rec, fail, one = np.empty(nd), np.empty(rho), np.empty(1), np.empty(1)
    fm, xm, c_obs = np.empty(n), np.empty(n), np.empty(1 + m)
    rel, vals = np.empty(DR.base.shape[1]), np.empty(DR.base.shape[1])
    for b in range(lo, hi):
        if status[b] != OK:
            continue
        fn = F[b]
        for k in range(k0, k1):
            j, t = k - k0, k * T
            # ---- sense: the plant's output, then the sensor's delay, bias, noise, rest
            _call(fn[F_OUTPUTS], TP[b], x[b], y_true, z, one)
            if has_sens:
                _delay_bias(S.steps[b], S.buf[b], S.bias[b], S.flags[b], k * sub, y_true, y)
            else:
                for i in range(p):
                    y[i] = y_true[i]
            for i in range(p):
                y[i] = y[i] + Nz[b, j, i]
            if has_sens:
                _sample(S.outlier_prob[b], S.outlier_size[b], S.quantum[b], S.dropout[b],
                        S.flags[b], S.last[b], SD[b, j], k, y)
            # ---- observe with the last input: the ESO (23) on g(y, u) of (22) at the last
            # sample, this one and their midpoint; a user's observer on the nominal drift at
            # the last and this measurement and their midpoint; or the BDO (4)
            if uobs[b]:
                if k == 0:
                    _call(fn[F_OSTART], UP[b], US[b], y, UW[b], UX[b])
                else:
                    for i in range(n):
                        xm[i] = 0.5 * (XP[b, i] + y[i])
                    _call(fn[F_DRIFT], NP[b], XP[b], u_prev[b], f0, one)
                    _call(fn[F_DRIFT], NP[b], xm, u_prev[b], fm, one)
                    _call(fn[F_DRIFT], NP[b], y, u_prev[b], f1, one)
                    c_obs[0] = T
                    for i in range(m):
                        c_obs[1 + i] = u_prev[b, i]
                    _call10(fn[F_OSTEP], UP[b], US[b], c_obs, XP[b], y, f0, fm, f1,
                            UW[b], UX[b])
                for i in range(n):
                    XP[b, i] = y[i]
                for i in range(n_w):
                    w_raw[i] = UW[b, i]
                xe = UX[b]
            elif eso[b]:
                if k == 0:
                    for i in range(N):
                        XH[b, i] = E.x0[b, i]
                else:
                    for i in range(p):
                        ym[i] = 0.5 * (YP[b, i] + y[i])
                    _call(fn[F_EXT], NP[b], YP[b], u_prev[b], g0, one)
                    _call(fn[F_EXT], NP[b], y, u_prev[b], g1, one)
                    _call(fn[F_EXT], NP[b], ym, u_prev[b], gm, one)
                    observe.eso_step(E.form[b], E.Phi[b], E.Gamma[b], E.B1[b], E.L[b],
                                     E.Lc[b], E.C[b], XH[b], g0, g1, gm, YP[b], y, ev, ep,
                                     ee, xn)
                    for i in range(N):
                        XH[b, i] = xn[i]
                for i in range(p):
                    YP[b, i] = y[i]
                for i in range(n_w):
                    w_raw[i] = XH[b, nx + i]
                xe = XH[b, :nx]
            else:
                if k == 0:
                    observe.bdo_start(O.L[b], O.w0[b], y, Z[b], W[b], XP[b])
                else:
                    _call(fn[F_DRIFT], NP[b], XP[b], u_prev[b], f0, one)
                    _call(fn[F_DRIFT], NP[b], y, u_prev[b], f1, one)
                    observe.bdo_step(O, b, T, y, f0, f1, Z[b], W[b], XP[b], s_n, s_rho, s_k)
                for i in range(kk):
                    for a in range(rho):
                        w_raw[i * rho + a] = W[b, i, a]
                xe = xh
            for i in range(n_w):
                w_use[i] = w_raw[i] if use[b] else 0.0
            # ---- control: eq. (18) through the nominal model's flat maps, or the user's
            c_t[0] = t
            _call(fn[F_REF], RP[b], c_t, R, one, one)
            if user[b]:
                if k == 0:
                    _call(fn[F_CSTART], CP[b], CS[b], y, w_raw, one)
                _call10(fn[F_CSTEP], CP[b], CS[b], c_t, y, w_raw, R, u_cmd, one, one, one)
            else:
                _call(fn[F_STATE], NP[b], y, w_raw, xe, xs)
                _call(fn[F_FLAT_OUT], NP[b], xs, w_use, Y, one)
                fl_virtual(Q[b], orders[b], Y, R, v)
                _call(fn[F_FLAT_IN], NP[b], xs, v, w_use, u_cmd)
            total = 0.0
            for i in range(m):
                total += u_cmd[i]
            if not math.isfinite(total):
                status[b], ticks[b], fail_t[b] = NOT_FINITE_INPUT, k, t
                for i in range(m):
                    fail_v[b, i] = u_cmd[i]
                break
            # ---- actuate: the plant's limits, then the actuator; the observer gets u
            for i in range(m):
                u[i] = min(max(u_cmd[i], lo_u[b, i]), hi_u[b, i])
                u_prev[b, i] = u[i]
            if has_act:
                _command(A.low[b], A.high[b], A.step[b], A.back[b], A.hist[b], A.r[b],
                         A.applied[b], A.saturated[b], A.delayed[b], k, u)
            if has_drift:   # p(t_n) of the tick's first physics step n = k sub (theta)
                drift_step(DR, target, b, (k * sub) * h, TP[b], rel, vals)
            # ---- check the state, record row k
            code = _bad_state(x[b], bound[b])
            if code != OK:
                status[b], ticks[b], fail_t[b] = code, k, t
                for i in range(n):
                    fail_v[b, i] = x[b, i]
                break
            r = row_of[k]
            if r >= 0:
                r_t[b, r] = t
                for i in range(n):
                    r_x[b, r, i] = x[b, i]
                for i in range(p):
                    r_y[b, r, i] = y[i]
                for i in range(m):
                    r_u[b, r, i] = A.applied[b, 0, i] if has_act else u[i]
                    r_sat[b, r, i] = (u[i] != u_cmd[i]) or (u[i] <= lo_u[b, i]) or \
                        (u[i] >= hi_u[b, i]) or (has_act and A.saturated[b, i])
                    if has_act:
                        r_ucmd[b, r, i] = u[i]
                for i in range(nd):
                    d[i] = D[b, j * sub, i]
                _call(fn[F_APPLIED], TP[b], d, w_rec, one, one)
                for i in range(rho):
                    r_w[b, r, i] = w_rec[i]
                for i in range(n_w):
                    r_what[b, r, i] = w_raw[i]
                for i in range(nx):
                    r_xhat[b, r, i] = UX[b, i] if uobs[b] else XH[b, i]
                for i in range(nz):
                    r_z[b, r, i] = z[i]
                for i in range(nz):
                    r_yref[b, r, i] = R[i]
                if has_drift:
                    for i in range(r_theta.shape[2]):
                        r_theta[b, r, i] = vals[i]
            ticks[b] = k + 1
            if k == n_ticks - 1:            # nothing after the last tick
                break
            # ---- plant: substeps with the applied input and each step's disturbance
            c_step[0] = h
            for s in range(sub):
                if has_drift and s:   # the drift of physics step n = k sub + s
                    drift_step(DR, target, b, (k * sub + s) * h, TP[b], rel, vals)
                for i in range(m):
                    c_step[1 + i] = A.applied[b, s, i] if has_act else u[i]
                for i in range(nd):
                    d[i] = D[b, j * sub + s, i]
                fail[0] = 0.0
                _call(fn[F_STEP], TP[b], x[b], c_step, d, fail)
                if fail[0] != 0.0:
                    status[b], fail_t[b] = PLANT_FAILURE, (k * sub + s + 1) * h
                    break
                if has_sens and _wants(S.want[b], S.buf[b], k * sub + s + 1):
                    _call(fn[F_OUTPUTS], TP[b], x[b], y_true, z, one)
                    _store(S.buf[b], k * sub + s + 1, y_true)
            if status[b] != OK:
                break


class ESOArrays(NamedTuple):
    """A group's ESO numbers (observers/eso_tick's shapes), stacked over members: form
    (B,) eso_tick.KINDS; Phi, Gamma, B1 (B, N, N); L, Lc (B, N, p); C (B, p, N); x0
    (B, N). Zero rows for members of another observer."""

    form: np.ndarray
    Phi: np.ndarray
    Gamma: np.ndarray
    B1: np.ndarray
    L: np.ndarray
    Lc: np.ndarray
    C: np.ndarray
    x0: np.ndarray


def stacked_eso(observers, T: float, p: int) -> ESOArrays:
    """The members' ESOArrays (``observers[b]`` an ESO, else inert rows), each ESO
    discretized for period T in its own form (ESO.discretize)."""
    from ..observers import eso_tick
    from ..observers.eso import ESO
    B = len(observers)
    N = max([o.sys.A.shape[-1] for o in observers if isinstance(o, ESO)] + [1])
    form = np.zeros(B, dtype=np.int64)
    Phi, Gamma, B1 = (np.zeros((B, N, N)) for _ in range(3))
    L, Lc, C, x0 = np.zeros((B, N, p)), np.zeros((B, N, p)), np.zeros((B, p, N)), \
        np.zeros((B, N))
    for b, o in enumerate(observers):
        if not isinstance(o, ESO):
            continue
        o.discretize(T)
        form[b] = eso_tick.KINDS[(o.form, o.hold)]
        Phi[b], Gamma[b] = o.Phi, o.Gamma
        if getattr(o, "B1", None) is not None:
            B1[b] = o.B1
        L[b] = np.asarray(o.L, float).reshape(N, p)
        if o.form == "current":
            Lc[b] = np.asarray(o.Lc, float).reshape(N, p)
        C[b] = np.asarray(o.sys.C, float).reshape(p, N)
        x0[b] = np.asarray(o.x0, float)
    return ESOArrays(form, Phi, Gamma, B1, L, Lc, C, x0)


# ---- protocol ---------------------------------------------------------------------------
def _kind(scenario):
    from ..registry import PLANTS
    return PLANTS.get(scenario.plant)


def unsupported(parts, scenario) -> str | None:
    """Why the composed loop cannot run this (None: it can): the plant kind's declared
    ticks (``PlantKind.compiled``) with a BDO (any order, form and hold), the ESO, a
    user's CompiledObserver (observers/compiled.py), feedback
    linearization (18) over the plant's flat maps, a reference with a compiled tick, any
    sensor and actuator model, and drift of the parameters in ``TruthTicks.fields``."""
    from ..controllers.compiled import CompiledController
    from ..controllers.flatness import FeedbackLinearization
    from ..observers.bdo import BDO
    from ..observers.compiled import CompiledObserver
    from ..reference_ticks import tick_of
    kind = _kind(scenario)
    cp = kind.compiled if kind is not None else None
    if cp is None:
        return "no compiled ticks declared (PlantKind.compiled)"
    reason = perturb.live_unsupported(getattr(parts, "live", None), cp.truth.fields,
                                      "not in the plant's true record, TruthTicks.fields")
    if reason is not None:
        return reason
    from ..observers import eso_tick
    from ..observers.eso import ESO
    obs, ctrl = parts.observer, parts.controller
    if type(obs) is ESO:
        if cp.belief.ext_drift is None:
            return "the ESO (the plant declares no ext_drift tick)"
        if (obs.form, obs.hold) not in eso_tick.KINDS or obs.sys.model is not parts.nominal \
                or obs.sys.n != len(parts.nominal.state):
            return f"the ESO's configuration (form {obs.form!r}, hold {obs.hold!r})"
    elif isinstance(obs, CompiledObserver):
        if obs.nominal is not parts.nominal or obs.n != len(parts.plant.output_signals):
            return "a compiled observer of another model or without the full state measured"
    elif type(obs) is not BDO:
        what = "no observer" if obs is None else f"the observer {type(obs).__name__}"
        return f"{what} (the composed loop runs the BDO, the ESO and a CompiledObserver)"
    if type(ctrl) is CompiledController:
        if ctrl.reference is not parts.reference:
            return "a compiled controller with a reference of its own"
    elif scenario.controller_type not in cp.controllers or \
            type(ctrl) is not FeedbackLinearization:
        return f"the controller {scenario.controller_type!r} ({type(ctrl).__name__})"
    elif ctrl.nominal is not parts.nominal or ctrl.reference is not parts.reference \
            or ctrl.use not in ("none", "continuous"):
        return f"the controller's configuration (use {ctrl.use!r})"
    if tick_of(parts.reference) is None:
        return f"the reference {type(parts.reference).__name__} (no compiled tick)"
    if len(parts.plant.extra_signals()) or getattr(ctrl, "recorded_signals", None):
        return "extra plant signals or recorded controller signals"
    return cp.check(parts.plant, parts.nominal)


def group_key(scenario) -> tuple:
    return ()  # every number is per member; sizes follow from batch.group_key's fields


def _stack(rows) -> np.ndarray:
    """Float rows padded with zeros to the longest, stacked."""
    rows = [np.asarray(r, float).ravel() for r in rows]
    out = np.zeros((len(rows), max(1, max(len(r) for r in rows))))
    for b, r in enumerate(rows):
        out[b, :len(r)] = r
    return out


class Group:
    """Members of one group: their records, function numbers and running state."""

    engine = ENGINE

    def __init__(self, parts_list, scenarios):
        from ..controllers.compiled import CompiledController
        from ..reference_ticks import tick_of
        sc0 = scenarios[0]
        B = len(parts_list)
        self.parts = parts_list
        self.T, self.sub, self.n_ticks = sc0.dt_control, sc0.substeps, sc0.n_ticks + 1
        self.h = sc0.dt_physics
        cp = _kind(sc0).compiled
        pl0, nom0, obs0 = parts_list[0].plant, parts_list[0].nominal, parts_list[0].observer
        n, m = len(pl0.state_signals), len(pl0.input_signals)
        p, nz = len(pl0.output_signals), len(pl0.controlled_signals)
        nd = sum(len(ch.signals) for ch in pl0.channels)
        from ..observers.eso import ESO
        rho = len(nom0.disturbance)
        from ..observers.compiled import CompiledObserver
        self.eso = np.array([isinstance(pt.observer, ESO) for pt in parts_list])
        self.uobs = np.array([isinstance(pt.observer, CompiledObserver) for pt in parts_list])
        kk = 1 if self.eso.any() or self.uobs.any() else obs0.k
        truth = [cp.truth.record(pt.plant) for pt in parts_list]
        self.TP = _stack([tp for tp, _ in truth])
        self.x = np.ascontiguousarray(np.stack([np.asarray(x0, float) for _, x0 in truth]))
        self.NP = _stack([cp.belief.record(pt.nominal) for pt in parts_list])
        ref_ticks = [tick_of(pt.reference) for pt in parts_list]
        self.RP = _stack([rec(pt.reference) for (_, rec), pt in zip(ref_ticks, parts_list)])
        ctrls = [pt.controller for pt in parts_list]
        self.user = np.array([isinstance(c, CompiledController) for c in ctrls])
        if self.user.any():   # the group's controller kind is one (batch.group_key)
            n_out = len(np.atleast_1d(parts_list[0].reference(0.0)))
            r_max = max(c.order for c in ctrls)
            self.orders = np.zeros((B, n_out), dtype=np.int64)
            self.use = np.zeros(B, dtype=np.bool_)
        else:
            n_out, r_max = len(ctrls[0].orders), max(max(c.orders) for c in ctrls)
            self.orders = np.array([c.orders for c in ctrls], dtype=np.int64)
            self.use = np.array([c.use == "continuous" for c in ctrls])
        self.Q = np.zeros((B, n_out, r_max))
        for b, c in enumerate(ctrls):
            for i, q in enumerate(getattr(c, "gains", ())):
                self.Q[b, i, :len(q)] = q
        self.CP = _stack([c.params if self.user[b] else () for b, c in enumerate(ctrls)])
        self.CS = np.zeros((B, max([1] + [c.state_size for b, c in enumerate(ctrls)
                                          if self.user[b]])))
        self.O = observe.stacked([None if self.eso[b] or self.uobs[b] else pt.observer
                                  for b, pt in enumerate(parts_list)], kk, rho, n, self.T)
        self.E = stacked_eso([pt.observer for pt in parts_list], self.T, p)
        self.XH, self.YP = np.zeros((B, self.E.x0.shape[1])), np.zeros((B, p))
        self.Z, self.W = np.zeros((B, kk, rho)), np.zeros((B, kk, rho))
        self.XP = np.zeros((B, n))
        self.lo_u = np.stack([np.broadcast_to(np.asarray(pt.plant.input_low, float), (m,))
                              for pt in parts_list])
        self.hi_u = np.stack([np.broadcast_to(np.asarray(pt.plant.input_high, float), (m,))
                              for pt in parts_list])
        self.bound = np.stack([np.full(n, np.inf) if pt.plant.state_bound is None else
                               np.asarray(pt.plant.state_bound, float) for pt in parts_list])
        self.u_prev = np.zeros((B, m))
        self.status = np.zeros(B, dtype=np.int64)
        self.ticks = np.zeros(B, dtype=np.int64)
        self.fail_t = np.zeros(B)
        self.fail_v = np.zeros((B, max(n, m)))
        self.has_sens, self.S = perturb.stacked_sensors(parts_list, p, self.sub)
        self.has_act, self.A = perturb.stacked_actuators(parts_list, m, self.sub)
        self._no_ucmd = np.zeros((B, 1, m))
        self._user_observers(parts_list, n, m)
        self.has_drift, self.DR, self.target = perturb.stacked_drift(parts_list,
                                                                     cp.truth.fields)
        self._no_theta = np.zeros((B, 1, 0))
        self.p = p
        n_tp, n_np, n_rp = self.TP.shape[1], self.NP.shape[1], self.RP.shape[1]
        kr = len(obs0.signals)   # the recorded w_hat: k rho estimates
        sizes = {   # the arrays each role's five pointers see (run_members' scratch)
            "step": ((n_tp, n, 1 + m, nd, 1), cp.truth.step),
            "outputs": ((n_tp, n, p, nz, 1), cp.truth.outputs),
            "applied": ((n_tp, nd, rho, 1, 1), cp.truth.applied),
            "drift": ((n_np, n, m, n, 1), cp.belief.drift),
            "flat_outputs": ((n_np, n, kr, n_out * r_max, 1), cp.belief.flat_outputs),
            "flat_input": ((n_np, n, n_out, kr, m), cp.belief.flat_input),
            "state_from": ((n_np, p, kr, max(1, len(obs0.state_signals)), n),
                           cp.belief.state_from)}
        self.keep = []
        row = []
        for role in ("step", "outputs", "applied", "drift", "state_from", "flat_outputs",
                     "flat_input"):
            shape, fn = sizes[role]
            num, keep = cfuncs.address(role, fn, shape)
            row.append(num)
            self.keep.append(keep)
        self.F = np.zeros((B, N_FN), dtype=np.uint64)
        self.F[:, :F_REF] = row
        if self.eso.any():
            num, keep = cfuncs.address("ext_drift", cp.belief.ext_drift,
                                       (n_np, p, m, self.XH.shape[1], 1))
            self.F[:, F_EXT] = num
            self.keep.append(keep)
        for b, (tick, _) in enumerate(ref_ticks):   # the reference: per member's class
            num, keep = cfuncs.address("reference", tick,
                                       (n_rp, 1, (r_max + 1) * n_out, 1, 1))
            self.F[b, F_REF] = num
            self.keep.append(keep)
        for b, c in enumerate(ctrls):   # a user's controller: its two functions
            if not self.user[b]:
                continue
            R_size = (r_max + 1) * n_out
            for col, role, fn, shape in (
                    (F_CSTART, "ctrl_start", c.start, (self.CP.shape[1], self.CS.shape[1],
                                                       p, kr, 1)),
                    (F_CSTEP, "ctrl_step", c.step_fn, (self.CP.shape[1], self.CS.shape[1],
                                                       1, p, kr, R_size, m, 1, 1, 1))):
                num, keep = cfuncs.address(role, fn, shape)
                self.F[b, col] = num
                self.keep.append(keep)
        for b, o in enumerate(pt.observer for pt in parts_list):   # a user's observer
            if not self.uobs[b]:
                continue
            own = (len(self.UP_rows[b]), o.state_size, n, o.k * o.rho, o.x_size)
            for col, role, shape in (
                    (F_OSTART, "obs_start", own),
                    (F_OSTEP, "obs_step", own[:2] + (1 + m, n, n, n, n, n) + own[3:])):
                num, keep = cfuncs.address(role, o.start if col == F_OSTART else o.step,
                                           shape)
                self.F[b, col] = num
                self.keep.append(keep)
        self.failure = cp.truth.failure_text

    def _user_observers(self, parts_list, n, m):
        """The members' CompiledObserver numbers (zero rows for other members): params
        for the period T (``params_for``), state, estimates, state estimate."""
        obs = [pt.observer if self.uobs[b] else None for b, pt in enumerate(parts_list)]
        self.UP_rows = [o.params_for(self.T) if o is not None else () for o in obs]
        self.UP = _stack(self.UP_rows)
        mine = [o for o in obs if o is not None]
        B = len(obs)
        self.US = np.zeros((B, max([1] + [o.state_size for o in mine])))
        self.UW = np.zeros((B, max([1] + [o.k * o.rho for o in mine])))
        self.UX = np.zeros((B, max([1] + [o.x_size for o in mine])))

    def run(self, k0, k1, D, N, rec):
        D = np.ascontiguousarray(D, dtype=float)
        N = np.ascontiguousarray(N, dtype=float)
        a = rec.arrays
        args = (k0, k1, self.n_ticks, self.T, self.h, self.sub, D, N, rec.row_of, self.F,
                self.TP, self.x, self.NP, self.RP, self.Q, self.orders, self.use, self.user,
                self.CP, self.CS, self.O, self.Z, self.W, self.XP, self.eso, self.E,
                self.XH, self.YP, self.lo_u, self.hi_u, self.bound, self.u_prev,
                self.status, self.ticks, self.fail_t, self.fail_v, a["t"], a["x"], a["y"],
                a["u"], a["saturated"], a["w"], a["w_hat"], a["x_hat"], a["z"], a["y_ref"],
                self.has_sens, self.S, perturb.sensor_draws(self.parts, k1 - k0, self.p),
                self.has_act, self.A, a.get("u_cmd", self._no_ucmd), self.uobs, self.UP,
                self.US, self.UW, self.UX, self.has_drift, self.DR, self.target,
                a.get("theta", self._no_theta))
        if cfuncs.jit_disabled():   # plain Python, member by member
            run_members(0, len(self.status), *args)
            return
        base.parallel_members(run_members, len(self.status), *args)

    def failure_text(self, b) -> str:
        code, t = int(self.status[b]), float(self.fail_t[b])
        plant = self.parts[b].plant
        if code == PLANT_FAILURE:
            return f"PlantFailure: {self.failure(self.TP[b], self.x[b].copy(), t)}"
        if code == NOT_FINITE_STATE:
            return f"PlantFailure: plant state is not finite at t = {t:.6g} s"
        if code == STATE_BOUND:   # as sim's check_state words it
            x, bound, sig = self.fail_v[b, :len(self.bound[b])], self.bound[b], \
                plant.state_signals
            i = int(np.argmax(np.abs(x) / bound))
            return (f"PlantFailure: diverged: |{sig.labels[i]}| = {abs(x[i]):.4g} "
                    f"{sig.units[i]} exceeds the plant's validity bound {bound[i]:.4g} at "
                    f"t = {t:.6g} s")
        if code == NOT_FINITE_INPUT:
            u = self.fail_v[b, :self.u_prev.shape[1]]
            return (f"PlantFailure: controller returned a non-finite input {u} at "
                    f"t = {t:.6g} s")
        return ""

    def close(self):
        pass
