"""The sampled-data closed loop. The only code that touches both the plant and the
observer/controller side.

Every controller tick k (t_k = k * dt_control)::

    y_k   = plant.measure() + seeded sensor noise
    obs.update(y_k, u_{k-1}, dt_control); est_k = obs.estimate()
    u_k   = clip(controller.step(t_k, y_k, est_k).u, plant limits)     # held until t_{k+1}
    record t_k, x(t_k), y_k, u_k, d(t_k), w(t_k), est_k, z(t_k), r(t_k)
    for each physics substep n: plant.step(u_k, disturbances.value(n, t_n))

With a ``sensor`` spec, y_k is the sensor's sample (:mod:`mjdob.sensors`: delay, bias, noise,
outliers, quantization, dropout hold); with an ``actuator`` spec, the plant gets the
range-, rate-limited and delayed input (:mod:`mjdob.actuators`), recorded as ``u``, while the
observer keeps getting the command (recorded as ``u_cmd``).
"""
from __future__ import annotations

import math

import numpy as np

from .disturbances import DisturbanceSignals
from .drift import Schedule, live_truth
from .errors import PlantFailure
# the parts and checks both loops share; re-exported here, where callers found them
from .loop_parts import Parts, Progress, finish, recorded_signals, signals_of  # noqa: F401
from .loop_parts import check_noise as _check_noise
from .loop_parts import check_state as _check_state
from .loop_parts import observe as _observe
from .plants.base import Plant
from .registry import OBSERVERS
from .results import Result, versions
from .scenario import Scenario


def build(scenario: Scenario, max_memory=None) -> Parts:
    """Build plant, nominal model, observer, controller, reference and disturbances.

    The one place that sees both sides of the boundary: the plant is built from the true
    parameters, everything the observer and controller get from the nominal ones, and no
    :class:`Scenario` is handed past this function. The belief side is built first so
    that a configuration error is reported before a MuJoCo model is compiled; the
    pre-flight checks (noise size, memory estimate, see :mod:`mjdob.preflight`) run once
    the plant's signals are known and before any large array is made.
    """
    if not isinstance(scenario, Scenario):
        from .errors import ConfigError
        raise ConfigError(f"scenario: expected a mjdob.Scenario, got a "
                          f"{type(scenario).__name__} (use mjdob.get_scenario or "
                          "mjdob.from_spec)")
    kind = scenario.kind
    kind.check(scenario)
    nominal = kind.nominal(scenario.params)   # no Scenario, no mismatch past this line
    observer = OBSERVERS[scenario.observer.type].build(scenario.observer, nominal)
    reference = kind.references[scenario.reference_type].build(scenario.reference)
    controller = kind.controllers[scenario.controller_type].build(scenario.controller,
                                                                  nominal, reference)
    plant = kind.plant(scenario.true_params(), scenario.dt_physics)
    # more children, same first two: the disturbance and noise streams keep their bits
    dist_seed, noise_seed, sensor_seed = np.random.SeedSequence(scenario.seed).spawn(3)
    try:
        from .preflight import check_delays
        check_delays(scenario, len(plant.output_signals.labels),
                     len(plant.input_signals.labels), max_memory)
        sensor, actuator = _perturbations(scenario, plant, sensor_seed)   # small arrays only
        _preflight(scenario, Parts(plant, nominal, observer, controller, reference, None,
                                   None, sensor=sensor, actuator=actuator), max_memory)
        dist = DisturbanceSignals(scenario.disturbances, plant.channels, scenario.horizon,
                                  plant.dt, np.random.default_rng(dist_seed))
        live = live_truth(scenario, plant, dist)
    except BaseException:
        plant.close()
        raise
    return Parts(plant, nominal, observer, controller, reference, dist,
                 np.random.default_rng(noise_seed), sensor=sensor, actuator=actuator,
                 live=live)


def _perturbations(scenario: Scenario, plant: Plant, seed):
    """The run's sensor and actuator models (None where the spec is the ideal one)."""
    from .actuators import build_actuator
    from .sensors import build_sensor
    sc = scenario
    return (build_sensor(sc.sensor, plant, sc.dt_physics, sc.substeps,
                         np.random.default_rng(seed)),
            build_actuator(sc.actuator, plant, sc.dt_physics, sc.dt_control, sc.substeps))


def _preflight(scenario: Scenario, parts: Parts, max_memory) -> None:
    """What needs the plant's signals and must hold before anything large is made.
    ``parts`` has everything but the disturbances (the noise arrays are what may be
    large) and the live truth; the drift's ``theta`` columns are counted from the spec."""
    from .disturbances import OU, White
    from .preflight import check_memory
    plant = parts.plant
    _check_noise(np.asarray(scenario.noise, dtype=float), plant)
    sig = signals_of(parts, scenario)
    if scenario.drift:
        sig["theta"] = Schedule(scenario.drift, scenario.true_params()).signals
    widths = {ch.name: len(ch.signals) for ch in plant.channels}
    noisy = sum(widths.get(t.channel, 0) for t in scenario.disturbances
                if isinstance(t, (White, OU)))
    cols = sum(len(s) for k, s in sig.items() if k not in ("saturated", "event"))
    check_memory(scenario, cols, len(sig["saturated"]), len(sig["d"]), noisy, max_memory)


class _Recorder:
    """Preallocated rows of the kept ticks (every ``record_every``-th and the last);
    truncated to the ticks reached. Flags are uint8."""

    def __init__(self, n_ticks: int, every: int, sizes: dict[str, int]):
        from .kernels.base import Recording
        self._rec = Recording(1, n_ticks, every, sizes)
        self.arrays = {k: v[0] for k, v in self._rec.arrays.items()}
        self.row_of, self.next_row = self._rec.row_of, self._rec.next_row
        self.ticks_done = 0

    def finish(self) -> dict[str, np.ndarray]:
        rows = int(np.searchsorted(self._rec.ticks, self.ticks_done))
        return {k: v[:rows] for k, v in self.arrays.items()}


ENGINES = ("auto", "numpy")


def run(scenario: Scenario, progress: Progress | None = None, engine: str = "auto",
        max_memory=None, controller=None) -> Result:
    """Run one scenario to its horizon; a diverging run comes back with ``status='failed'``
    and everything recorded up to the failure.

    ``engine``: ``auto`` runs a compiled kernel (:mod:`mjdob.kernels`) when one implements
    every component of the scenario, else the generic loop, which it also falls back to
    (with one line on stderr) where the kernel cannot be compiled; ``numpy`` always runs
    the generic loop (the reference the kernels are tested against). ``Result.engine``
    says which ran. ``max_memory``: refuse a run estimated above this size (bytes or
    "16G"; default ``$MJDOB_MAX_MEMORY`` or 4 GiB, see :mod:`mjdob.preflight`).
    ``controller``: a function ``f(t, y, estimate, reference) -> u`` or a python-control
    system run in place of the scenario's controller
    (:mod:`mjdob.controllers.function`)."""
    from .validation import check_choice
    check_choice("engine", engine, ENGINES)
    parts = build_with(scenario, max_memory, controller)
    try:
        module = kernel_for(parts, scenario) if engine == "auto" else None
        res = None
        if module is not None:
            res = run_kernel(module, [parts], [scenario], progress)
            if res is None:
                parts.plant.close()
                parts = build_with(scenario, max_memory, controller)
        res = finish(res[0], parts) if res is not None else \
            finish(run_loop(scenario, parts, progress), parts)
    finally:
        parts.plant.close()
    from .progress import runs_done
    runs_done(1)   # a command's progress bar, if one is current (mjdob.progress)
    return res


def build_with(scenario: Scenario, max_memory=None, controller=None) -> Parts:
    """:func:`build`, with the scenario's controller replaced by ``controller`` when one
    is given (a function or python-control system; it sees what any controller sees)."""
    parts = build(scenario, max_memory)
    if controller is not None:
        from .controllers.function import as_controller
        plant, obs = parts.plant, parts.observer
        sizes = {"y": len(plant.output_signals), "y_ref": len(plant.controlled_signals),
                 "w_hat": len(obs.signals) if obs is not None else 0,
                 "u": len(plant.input_signals)}
        try:
            parts.controller = as_controller(controller, parts.reference, sizes,
                                             scenario.dt_control)
        except BaseException:
            plant.close()
            raise
    return parts


def run_kernel(module, parts: list[Parts], scenarios: list[Scenario], progress=None):
    """The members' Results from ``module``'s kernel, or None where it cannot be compiled
    (said once on stderr). The caller then builds the parts afresh for the numpy loop: the
    kernel has already drawn the first chunk's noise and disturbances."""
    from .kernels.driver import run_group
    from .kernels.jitcache import KernelUnavailable, unavailable
    try:
        return run_group(module, parts, scenarios, scenarios[0].record_every, progress)
    except KernelUnavailable as err:
        unavailable(module.__name__.rpartition(".")[2], str(err))
        return None


def kernel_for(parts: Parts, scenario: Scenario):
    """The kernel module that implements every component of this run, or None."""
    from .kernels.select import kernel_for as select
    return select(parts, scenario)


class Loop:
    """The generic sampled-data loop (numpy, any components) as a generator of ticks, so
    that :func:`run_loop` and :class:`mjdob.env.Env` step the very same code: at each tick
    :meth:`ticks` yields ``(k, t, y, est)`` (measurement and estimate made, nothing yet
    recorded) and is sent the tick's :class:`~mjdob.signals.ControlOutput`; a
    :class:`~mjdob.errors.PlantFailure` (or a floating-point error) thrown in at the yield
    ends the run as a failed one, like one raised in the loop itself. Drive it under
    ``np.errstate(all="raise")``, as :func:`run_loop` does."""

    def __init__(self, scenario: Scenario, parts: Parts):
        self.scenario, self.parts = scenario, parts
        self.signals = signals_of(parts, scenario)
        self.n_ticks = scenario.n_ticks + 1
        self.rec = _Recorder(self.n_ticks, scenario.record_every,
                             {k: len(s) for k, s in self.signals.items()
                              if k not in ("t", "event")})
        self.status, self.failure = "ok", ""

    def ticks(self, progress: Progress | None = None):
        """The generator of the run's ticks (see the class); returns when the run ends."""
        try:
            yield from self._ticks(progress)
        except (PlantFailure, FloatingPointError, np.linalg.LinAlgError) as err:
            self.status, self.failure = "failed", f"{type(err).__name__}: {err}"

    def _ticks(self, progress):
        scenario, parts, rec = self.scenario, self.parts, self.rec
        plant, obs, ref, dist, live = (parts.plant, parts.observer, parts.reference,
                                       parts.disturbances, parts.live)
        sensor, act = parts.sensor, parts.actuator   # None: ideal (mjdob/sensors, actuators)
        n_ticks = self.n_ticks
        A, row_of = rec.arrays, rec.row_of
        noise = np.asarray(scenario.noise, dtype=float)
        _check_noise(noise, plant)
        T, sub = scenario.dt_control, scenario.substeps
        rho = len(parts.nominal.disturbance)
        lo, hi = plant.input_low, plant.input_high
        plant.reset()
        u = np.zeros(len(plant.input_signals))
        n = 0
        every = max(1, n_ticks // 100)
        for k in range(n_ticks):
            t = k * T
            y = plant.measure()
            if sensor is not None:   # delay, bias
                y = sensor.before_noise(n, y)
            if noise.size:
                y = y + noise * parts.noise_rng.standard_normal(len(y))
            if sensor is not None:   # outliers, quantization, dropout hold
                y = sensor.after_noise(k, y)
            est = _observe(obs, k, y, u, T, rho)
            out = yield k, t, y, est
            u_cmd = np.asarray(out.u, dtype=float)
            if not math.isfinite(float(u_cmd.sum())):
                raise PlantFailure(f"controller returned a non-finite input {u_cmd} at "
                                   f"t = {t:.6g} s")
            u = np.minimum(np.maximum(u_cmd, lo), hi)
            if act is not None:      # range, rate, delay; the observer gets u
                act.command(k, u)
            D = dist.block(n, sub)  # this tick's physics steps; row 0 is recorded
            if live is not None:    # drift and state-dependent terms of step n
                live.before_step(plant, n, D[0])
            d = dist.split(D[0])
            x = plant.state()
            _check_state(x, plant, t)
            i = row_of[k]
            if i >= 0:  # rows are preallocated; assignment copies
                A["t"][i], A["x"][i], A["y"][i], A["u"][i] = t, x, y, u
                A["saturated"][i] = (u != u_cmd) | (u <= lo) | (u >= hi)
                if act is not None:  # u: what the plant gets; u_cmd: the command
                    A["u"][i], A["u_cmd"][i] = act.applied(0), u
                    A["saturated"][i] |= act.saturated
                A["d"][i] = D[0]
                A["d_dot"][i] = dist.derivative_block(np.array([t]))[0]
                A["w"][i] = plant.nominal_disturbance(d)
                if obs is not None:
                    A["w_hat"][i] = est.flat()
                    if est.x is not None:
                        A["x_hat"][i] = est.x
                A["z"][i], A["y_ref"][i] = plant.controlled(), ref(t)
                if out.plan is not None and "plan" in A:  # event control: its test
                    A["plan"][i], A["deviation"][i] = out.plan, out.deviation
                if A["extra"].shape[1]:
                    A["extra"][i] = list(plant.extras().values())
                if live is not None:
                    live.record(A, i)
            if out.event:  # counted into the next kept row
                A["event"][rec.next_row[k]] += 1
            rec.ticks_done = k + 1
            if progress is not None and (k % every == 0 or k == n_ticks - 1):
                progress(k + 1, n_ticks)
            if k == n_ticks - 1:
                break
            for j in range(sub):
                if live is not None and j:
                    live.before_step(plant, n, D[j])
                plant.step(u if act is None else act.applied(j),
                           d if j == 0 else dist.split(D[j]))
                n += 1
                if sensor is not None and sensor.wants(n):  # a delayed channel's step
                    sensor.store(n, plant.measure())

    def result(self) -> Result:
        """The ticks done so far as a Result, with its metrics."""
        res = Result(arrays=self.rec.finish(), signals=self.signals,
                     spec=self.scenario.to_dict(), status=self.status, failure=self.failure,
                     versions=versions(), engine="numpy")
        from .metrics import compute_all
        res.metrics = compute_all(res)
        return res


def run_loop(scenario: Scenario, parts: Parts, progress: Progress | None = None) -> Result:
    """The generic sampled-data loop (numpy, any components): the reference. Drives
    :class:`Loop` with the scenario's controller."""
    loop, ctrl = Loop(scenario, parts), parts.controller
    ticks = loop.ticks(progress)
    with np.errstate(all="raise"):
        try:
            k, t, y, est = next(ticks)
            while True:
                try:
                    if k == 0:
                        ctrl.reset(t, y, est)
                    out = ctrl.step(t, y, est)
                except (PlantFailure, FloatingPointError, np.linalg.LinAlgError) as err:
                    k, t, y, est = ticks.throw(err)   # the loop records the failure
                    continue
                k, t, y, est = ticks.send(out)
        except StopIteration:
            pass
    return loop.result()
