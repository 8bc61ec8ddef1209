"""The generic lockstep batch loop: :func:`mjdob.sim.run_loop` for ``B`` members at once,
with the belief side stepped once per tick for the whole batch.

The numpy counterpart of the compiled kernels (:mod:`mjdob.kernels`), for any components
that stack (:func:`supports_batch`): the built-in nominal models, observers, controllers
and references all do. Every member keeps its own plant (stepped member by member), its
own disturbance signals and sensor-noise stream; the observers, controllers and
references of all members are stacked into one object each (``type(obj).stack``) whose
parameters and state carry a leading member axis.

The tick is the one of :func:`mjdob.sim.run_loop`, in the same order::

    y_b   = plant_b.measure() + noise_b                            (per member)
    obs.reset / obs.update(Y, U, T); est = obs.estimate()           (whole batch)
    ctrl.reset (tick 0); out = ctrl.step(t, Y, est)                 (whole batch)
    members with a non-finite input fail; U = clip(out.u, limits)   (masks)
    per member: D = disturbances.block, x = state, _check_state, record the row,
                count its event, then substeps of plant_b.step

Failures are per member: a member whose state is not finite or leaves its plant's
validity bound, whose input is not finite, whose plant raises, or whose controller reaches
a guarded singularity stops at that tick (its rows are kept, its status is ``failed`` with
the failure text of the single run) and the batch goes on without it. Should the batched
observer or controller raise for a reason that names no member (a floating-point error in
the batch arithmetic), that tick is redone member by member with each member's own
(unbatched) objects, so that exactly the members that fail alone fail here too.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .errors import ConfigError, PlantFailure
from .kernels.base import Recording
from .results import Result, versions
from .signals import ControlOutput, NoEstimate, StackError, stack_values

Progress = Callable[[int, int], None]

#: what stops one member (as in the generic loop)
_FAILURES = (PlantFailure, FloatingPointError, np.linalg.LinAlgError)
#: bytes of disturbance blocks evaluated at once, all members together
CHUNK_BYTES = 32 * 2**20


def _stack_belief(parts_list: Sequence) -> tuple:
    """The members' observers, controllers and references, each stacked into one."""
    obs = stack_values([p.observer for p in parts_list], "observer")
    ctrl = stack_values([p.controller for p in parts_list], "controller")
    ref = stack_values([p.reference for p in parts_list], "reference")
    for name, obj in (("controller", ctrl), ("reference", ref)):
        if obj is None:
            raise StackError(f"{name}: every member needs one")
    return obs, ctrl, ref


def supports_batch(parts_list: Sequence) -> bool:
    """Whether every member's observer, controller and reference stack into one batched
    object each (same types and structure; see :class:`~mjdob.signals.Batchable`).

    Parameters
    ----------
    parts_list : sequence of :class:`~mjdob.sim.Parts`

    Returns
    -------
    bool
    """
    if not parts_list:
        return False
    if any(p.sensor is not None or p.actuator is not None for p in parts_list):
        return False  # sensor and actuator models run in the generic loop (sim.run_loop)
    if any(getattr(p, "live", None) is not None for p in parts_list):
        return False  # drift or a state-dependent disturbance: member by member
    try:
        _stack_belief(parts_list)
    except StackError:
        return False
    return True


def _text(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}"


class _Members:
    """The running members: ``alive[r]`` is the member index of row r of the batched
    belief-side objects and per-row arrays."""

    def __init__(self, B: int, obs, ctrl, ref, m: int):
        self.alive = np.arange(B)
        self.obs, self.ctrl, self.ref = obs, ctrl, ref
        self.u = np.zeros((B, m))
        self.status = ["ok"] * B
        self.failure = [""] * B

    def fail(self, b: int, text: str) -> None:
        self.status[b], self.failure[b] = "failed", text

    def keep(self, rows: np.ndarray, done: tuple[str, ...] = ()) -> None:
        """Go on with rows ``rows`` only (an index array into the current rows); the
        objects named in ``done`` already hold just those rows."""
        if len(rows) == len(self.alive):
            return
        self.alive = self.alive[rows]
        self.u = self.u[rows]
        if len(rows):
            for name in ("obs", "ctrl", "ref"):
                obj = getattr(self, name)
                if name not in done and obj is not None:
                    setattr(self, name, obj.take(rows))


def _observe_batch(obs, k: int, Y: np.ndarray, U: np.ndarray, T: float, rho: int):
    if obs is None:
        return NoEstimate(np.zeros((len(Y), rho)))
    if k == 0:
        obs.reset(Y, U)
    else:
        obs.update(Y, U, T)
    return obs.estimate()


def _observe_each(M: _Members, k: int, Y, T: float, rho: int):
    """The observer tick member by member (after the batched one raised): the update is
    atomic, so row r of ``M.obs`` is member r before this tick. Returns the survivors'
    rows and their stacked estimate; ``M.obs`` holds their state after the tick."""
    from .loop_parts import observe as _observe
    rows, objs, ests = [], [], []
    for r, b in enumerate(M.alive):
        o = M.obs.take(r)
        try:
            ests.append(_observe(o, k, Y[r], M.u[r], T, rho))
        except _FAILURES as err:
            M.fail(b, _text(err))
            continue
        rows.append(r)
        objs.append(o)
    if objs:
        M.obs = type(objs[0]).stack(objs)
        return np.array(rows, dtype=int), type(ests[0]).stack(ests)
    return np.array(rows, dtype=int), None


def _control_each(M: _Members, k: int, t: float, Y, est):
    """The controller tick member by member (after the batched one raised)."""
    rows, objs, us, events, plans = [], [], [], [], []
    for r, b in enumerate(M.alive):
        c = M.ctrl.take(r)
        e = est.take(r)
        try:
            if k == 0:
                c.reset(t, Y[r], e)
            out = c.step(t, Y[r], e)
        except _FAILURES as err:
            M.fail(b, _text(err))
            continue
        rows.append(r)
        objs.append(c)
        us.append(np.asarray(out.u, dtype=float))
        events.append(bool(out.event))
        plans.append((out.plan, out.deviation))
    if objs:
        M.ctrl = type(objs[0]).stack(objs)
        plan = dev = None
        if plans[0][0] is not None:
            plan, dev = np.stack([p for p, _ in plans]), np.array([d for _, d in plans])
        return np.array(rows, dtype=int), ControlOutput(np.stack(us), np.array(events),
                                                        plan, dev)
    return np.array(rows, dtype=int), None


def _shrink(M: _Members, rows: np.ndarray, *arrays, done: tuple[str, ...] = ()):
    """Keep rows ``rows`` of the members and of each per-row array (or estimate)."""
    M.keep(rows, done)
    return [a if a is None else (a[rows] if isinstance(a, np.ndarray) else a.take(rows))
            for a in arrays]


def _control(M: _Members, k: int, t: float, Y, est):
    """The batched controller tick; members at a guarded singularity fail and the rest
    go on; any other error is resolved member by member."""
    from .controllers.flatness import GuardFailure
    while len(M.alive):
        try:
            if k == 0:
                M.ctrl.reset(t, Y, est)
            return Y, est, M.ctrl.step(t, Y, est)
        except GuardFailure as err:
            for r, text in zip(err.members, err.messages):
                M.fail(M.alive[r], _text(PlantFailure(text)))
            rows = np.setdiff1d(np.arange(len(M.alive)), err.members)
            Y, est = _shrink(M, rows, Y, est)
        except _FAILURES:
            rows, out = _control_each(M, k, t, Y, est)
            # M.ctrl already holds the survivors
            Y, est = _shrink(M, rows, Y, est, done=("ctrl",))
            return Y, est, out
    return Y, est, None


def _check_members(scenarios, parts_list, signals) -> None:
    if not scenarios or len(scenarios) != len(parts_list):
        raise ConfigError(f"run_loop_batch: expected one Parts per scenario, got "
                          f"{len(parts_list)} for {len(scenarios)}")
    sc0 = scenarios[0]
    key0 = (sc0.n_ticks, sc0.dt_control, sc0.substeps, sc0.record_every)
    sizes0 = {k: len(s) for k, s in signals[0].items()}
    for i, (sc, sig) in enumerate(zip(scenarios, signals)):
        key = (sc.n_ticks, sc.dt_control, sc.substeps, sc.record_every)
        if key != key0:
            raise ConfigError(f"run_loop_batch: member {i} does not run in lockstep with "
                              f"member 0 (ticks, dt_control, substeps, record_every: {key} "
                              f"vs {key0})")
        if {k: len(s) for k, s in sig.items()} != sizes0:
            raise ConfigError(f"run_loop_batch: member {i} records other columns than "
                              "member 0 (another plant kind or observer)")


def run_loop_batch(scenarios: Sequence, parts_list: Sequence,
                   progress: Progress | None = None) -> list[Result]:
    """Run ``B`` members in lockstep; one :class:`~mjdob.results.Result` per member, in
    order, each what ``mjdob.run(scenario, engine="numpy")`` gives (see the module
    docstring for the tick and for failures).

    Parameters
    ----------
    scenarios : sequence of B Scenario
        Same number of ticks, ``dt_control``, substeps and recording period.
    parts_list : sequence of B Parts
        ``mjdob.sim.build(scenario)`` of each; the plants are reset here and left open
        (the caller closes them). Their observers, controllers and references must stack
        (:func:`supports_batch`).
    progress : callable(done, total), optional
        Called with ticks done of the whole batch.

    Returns
    -------
    list of Result
        Status ``failed`` with the single run's failure text for a member that stopped;
        its rows up to the failure are kept. ``y`` is aliased to ``x`` where the single
        run aliases it (:func:`mjdob.sim.finish`).
    """
    from .metrics import compute_all
    from .loop_parts import check_noise as _check_noise
    from .loop_parts import check_state as _check_state
    from .loop_parts import finish, signals_of
    scenarios, parts_list = list(scenarios), list(parts_list)
    signals = [signals_of(p, sc) for p, sc in zip(parts_list, scenarios)]
    _check_members(scenarios, parts_list, signals)
    B, sc0 = len(scenarios), scenarios[0]
    n_ticks = sc0.n_ticks + 1
    rec = Recording(B, n_ticks, sc0.record_every,
                    {k: len(s) for k, s in signals[0].items() if k not in ("t", "event")})
    A, row_of, next_row = rec.arrays, rec.row_of, rec.next_row
    noise = [np.asarray(sc.noise, dtype=float) for sc in scenarios]
    for nz, p in zip(noise, parts_list):
        _check_noise(nz, p.plant)
    T, sub = sc0.dt_control, sc0.substeps
    rho = len(parts_list[0].nominal.disturbance)
    plants = [p.plant for p in parts_list]
    dists = [p.disturbances for p in parts_list]
    LO = np.stack([np.asarray(p.input_low, float) for p in plants])
    HI = np.stack([np.asarray(p.input_high, float) for p in plants])
    with_extra = A["extra"].shape[2] > 0
    with_obs = parts_list[0].observer is not None
    obs, ctrl, ref = _stack_belief(parts_list)
    M = _Members(B, obs, ctrl, ref, len(plants[0].input_signals))
    n_x = len(signals[0]["x"])
    BOUND = np.stack([np.full(n_x, np.inf) if p.state_bound is None
                      else np.asarray(p.state_bound, float) for p in plants])
    nd = len(signals[0]["d"])
    chunk = max(1, min(n_ticks, CHUNK_BYTES // max(1, 8 * B * sub * max(nd, 1))))
    k0 = k1 = 0
    ticks_done = np.zeros(B, dtype=np.int64)
    for p in plants:
        p.reset()
    n = 0
    every = max(1, n_ticks // 100)
    with np.errstate(all="raise"):
        for k in range(n_ticks):
            if not len(M.alive):
                break
            t = k * T
            # ---- measurements (per member: its own plant and noise stream)
            ys, rows = [], []
            for r, b in enumerate(M.alive):
                try:
                    y = plants[b].measure()
                    if noise[b].size:
                        y = y + noise[b] * parts_list[b].noise_rng.standard_normal(len(y))
                except _FAILURES as err:
                    M.fail(b, _text(err))
                    continue
                ys.append(np.asarray(y, dtype=float))
                rows.append(r)
            M.keep(np.array(rows, dtype=int))
            if not len(M.alive):
                break
            Y = np.stack(ys)
            # ---- belief side, once for the whole batch
            try:
                est = _observe_batch(M.obs, k, Y, M.u, T, rho)
            except _FAILURES:
                rows, est = _observe_each(M, k, Y, T, rho)
                (Y,) = _shrink(M, rows, Y, done=("obs",))
                if not len(M.alive):
                    break
            Y, est, out = _control(M, k, t, Y, est)
            if out is None:
                break
            U_cmd = np.asarray(out.u, dtype=float)
            events = np.broadcast_to(np.asarray(out.event, dtype=bool), (len(M.alive),))
            plan, dev = out.plan, out.deviation   # event-based control: recorded, else None
            with np.errstate(over="ignore", invalid="ignore"):
                finite = np.isfinite(U_cmd.sum(axis=-1))
            if not finite.all():
                for r in np.flatnonzero(~finite):
                    M.fail(M.alive[r], _nonfinite_text(U_cmd[r], t))
                keep = np.flatnonzero(finite)
                Y, est, U_cmd, events, plan, dev = _shrink(M, keep, Y, est, U_cmd, events,
                                                           plan, dev)
                if not len(M.alive):
                    break
            lo, hi = LO[M.alive], HI[M.alive]
            U = np.minimum(np.maximum(U_cmd, lo), hi)
            M.u = U
            i = row_of[k]
            if i >= 0:
                sat = (U != U_cmd) | (U <= lo) | (U >= hi)
                w_hat = est.flat() if with_obs else None
            # ---- plant side, member by member
            if k >= k1:   # disturbances of the next chunk of ticks, as the kernels' driver
                k0, k1 = k, min(n_ticks, k + chunk)
                blocks = {b: dists[b].block(k0 * sub, (k1 - k0) * sub) for b in M.alive}
                kept = np.flatnonzero(row_of[k0:k1] >= 0)
                d_dots = {b: dict(zip(kept + k0, dists[b].derivative_block((kept + k0) * T)))
                          for b in M.alive}
            ok = np.ones(len(M.alive), dtype=bool)
            Ds, ds = [None] * len(M.alive), [None] * len(M.alive)
            X = np.empty((len(M.alive), n_x))
            for r, b in enumerate(M.alive):
                try:
                    D = blocks[b][(k - k0) * sub:(k - k0 + 1) * sub]  # row 0 is recorded
                    d = dists[b].split(D[0])
                    X[r] = plants[b].state()
                except _FAILURES as err:
                    M.fail(b, _text(err))
                    ok[r] = False
                    continue
                Ds[r], ds[r] = D, d
            with np.errstate(over="ignore", invalid="ignore"):
                suspect = ok & (~np.isfinite(X.sum(axis=1))
                                | (np.abs(X) > BOUND[M.alive]).any(axis=1))
            for r in np.flatnonzero(suspect):   # the single run's check, and its words
                b = M.alive[r]
                try:
                    _check_state(X[r], plants[b], t)
                except _FAILURES as err:
                    M.fail(b, _text(err))
                    ok[r] = False
            if i >= 0:
                for r, b in enumerate(M.alive):
                    if not ok[r]:
                        continue
                    plant = plants[b]
                    try:
                        A["d"][b, i] = Ds[r][0]
                        A["d_dot"][b, i] = d_dots[b][k]
                        A["w"][b, i] = plant.nominal_disturbance(ds[r])
                        A["z"][b, i] = plant.controlled()
                        if with_extra:
                            A["extra"][b, i] = list(plant.extras().values())
                    except _FAILURES as err:
                        M.fail(b, _text(err))
                        ok[r] = False
            live = M.alive[ok]
            if i >= 0 and len(live):
                A["x"][live, i] = X[ok]
                A["t"][live, i] = t
                A["y"][live, i] = Y[ok]
                A["u"][live, i] = U[ok]
                A["saturated"][live, i] = sat[ok]
                if with_obs:
                    A["w_hat"][live, i] = w_hat[ok]
                    if est.x is not None:
                        A["x_hat"][live, i] = est.x[ok]
                A["y_ref"][live, i] = M.ref(t)[ok]
                if plan is not None and "plan" in A:
                    A["plan"][live, i], A["deviation"][live, i, 0] = plan[ok], dev[ok]
            A["event"][M.alive[ok & events], next_row[k]] += 1  # into the next kept row
            ticks_done[live] = k + 1
            if progress is not None and (k % every == 0 or k == n_ticks - 1):
                progress(k + 1, n_ticks)
            if k < n_ticks - 1:
                for r, b in enumerate(M.alive):
                    if not ok[r]:
                        continue
                    D, d = Ds[r], ds[r]
                    try:
                        for j in range(sub):
                            plants[b].step(U[r], d if j == 0 else dists[b].split(D[j]))
                    except _FAILURES as err:
                        M.fail(b, _text(err))
                        ok[r] = False
                n += sub
            if not ok.all():
                M.keep(np.flatnonzero(ok))
    results = []
    for b, (sc, p) in enumerate(zip(scenarios, parts_list)):
        rows = int(np.searchsorted(rec.ticks, ticks_done[b]))
        arrays = {key: v[b, :rows].copy() for key, v in A.items()}
        res = Result(arrays=arrays, signals=signals[b], spec=sc.to_dict(),
                     status=M.status[b], failure=M.failure[b], versions=versions(),
                     engine="numpy")
        res.metrics = compute_all(res)
        results.append(finish(res, p))
    return results


def _nonfinite_text(u_cmd: np.ndarray, t: float) -> str:
    """The single run's words for a non-finite input (or the overflow its sum raises)."""
    try:
        float(u_cmd.sum())
    except FloatingPointError as err:
        return _text(err)
    return _text(PlantFailure(f"controller returned a non-finite input {u_cmd} at "
                              f"t = {t:.6g} s"))
