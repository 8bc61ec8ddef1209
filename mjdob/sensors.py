"""Sensor imperfections per output channel: delay, bias, outliers, quantization, dropouts.

The scenario section ``sensor`` (TOML table ``[sensor]``, ``--set sensor.bias=[...]``) is a
:class:`SensorSpec`. Each field is empty (off), one value (the same for every output) or one
value per output channel of the plant (``plant.output_signals``; the sizes are checked when
the run is built, naming the output labels).

What the observer and the controller get at controller tick k (t_k = k dt_control), for
each output channel i, in this order::

    y_true(t_k - delay_i)       the plant's output, delayed (physics-step resolution;
                                before t = delay_i the initial output y_true(0) is held)
    + bias_i                    constant offset, output units
    + noise_i N(0, 1)           the scenario's top-level white ``noise`` (unchanged)
    + s outlier_size_i          with probability outlier_prob_i per sample, s = -1 or +1
                                with equal probability
    -> quantum_i round(. / quantum_i)      round to nearest (error <= quantum_i / 2)
    -> dropout                  with probability dropout_i the sample is lost and the last
                                delivered sample is held (the sample at t = 0 is always
                                delivered: the receiver starts with one)

Why this order: the delay is a transport delay of the physical signal (the sensor, or the
link behind it, reports late), so it acts on the true output; bias, noise and outliers are
errors of the sensing element and its analog path, added to the value it senses; the
quantizer (the ADC) comes last on the value, so every delivered sample lies on its grid;
a dropout loses a whole, already digitized sample on the link, and the receiver holds the
last one it got. (Delaying white noise or not is the same process, so the noise is drawn at
the tick, from the scenario's unchanged noise stream.)

The delay is resolved at the physics step: ``delay_i`` must be a whole multiple of
``dt_physics`` (not only of ``dt_control``); the loop samples the plant's output at the
physics steps a delayed channel needs (``Sensor.wants``), none else.

Randomness (dropouts, outliers) comes from its own stream, a third child of the scenario's
seed (``SeedSequence(seed).spawn(...)[2]``; the disturbance and noise streams keep their
bits). Every tick with a random component draws the same three uniforms per channel
(dropout, outlier, sign), whatever the probabilities: two runs that differ only in a
probability share their draws (common random numbers), and a larger probability loses or
spikes a superset of the samples.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from .errors import ConfigError
from .validation import check_finite, from_dict, show


def per_channel(values, labels, field: str, what: str = "values") -> np.ndarray:
    """``values`` (empty, one, or one per channel) as one float per channel of ``labels``;
    empty gives zeros. ConfigError naming ``field``, the labels and the allowed sizes."""
    arr = np.asarray(values, dtype=float).ravel()
    n = len(labels)
    if arr.size == 0:
        return np.zeros(n)
    if arr.size == 1:
        return np.full(n, arr[0])
    if arr.size != n:
        names = ", ".join(labels)
        allowed = (f"0 or 1 {what} (none, or one for the one channel {names})" if n == 1 else
                   f"0, 1 or {n} {what} (none, one for all, or one per channel {names})")
        raise ConfigError(f"{field}: expected {allowed}, got {arr.size}")
    return arr.copy()


def delay_steps(field: str, delays, dt_physics: float) -> tuple[int, ...]:
    """Each delay (s) as a whole number of physics steps; ConfigError unless each is one."""
    out = []
    for i, d in enumerate(delays):
        steps = d / dt_physics
        if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0):
            raise ConfigError(f"{field}[{i}]: must be a whole multiple of dt_physics "
                              f"({dt_physics} s), got {d} s = {steps:.6g} physics steps")
        out.append(int(round(steps)))
    return tuple(out)


def _nonneg(where: str, name: str, values, high: float | None = None,
            closed: bool = True) -> None:
    check_finite(f"{where}.{name}", values)
    for i, v in enumerate(values):
        if v < 0 or (high is not None and (v > high if closed else v >= high)):
            rng = f"in [0, {high}]" if closed else f"in [0, {high})"
            raise ConfigError(f"{where}.{name}[{i}]: must be "
                              f"{rng if high is not None else '>= 0'}, got {show(v)}")


@dataclass(frozen=True)
class SensorSpec:
    """Sensor imperfections per output channel (empty: off; one value: every output; else
    one per output). The order they act in is in the module docstring.

    bias: added to each measurement, output units.
    delay: s, a whole multiple of dt_physics; tick k uses y(t_k - delay).
    quantum: quantization step q, output units; round to nearest (0: none).
    dropout: probability per sample that it is lost (the last delivered one is held), < 1.
    outlier_prob: probability per sample of an outlier spike.
    outlier_size: the spike's magnitude, output units (its sign is random).
    """

    bias: tuple[float, ...] = ()           # output units
    delay: tuple[float, ...] = ()          # s
    quantum: tuple[float, ...] = ()        # output units
    dropout: tuple[float, ...] = ()        # probability per sample
    outlier_prob: tuple[float, ...] = ()   # probability per sample
    outlier_size: tuple[float, ...] = ()   # output units

    def validate(self, where):
        check_finite(f"{where}.bias", self.bias)
        _nonneg(where, "delay", self.delay)
        _nonneg(where, "quantum", self.quantum)
        _nonneg(where, "dropout", self.dropout, 1.0, closed=False)
        _nonneg(where, "outlier_prob", self.outlier_prob, 1.0)
        _nonneg(where, "outlier_size", self.outlier_size)
        if any(self.outlier_prob) and not any(self.outlier_size):
            raise ConfigError(f"{where}.outlier_size: needed (> 0) when outlier_prob is set, "
                              f"got {list(self.outlier_size)}")

    @property
    def active(self) -> bool:
        """Whether any imperfection is on (an all-zero spec is the ideal sensor)."""
        return any(any(getattr(self, f.name)) for f in fields(self))


def checked(data, dt_physics: float, where: str = "sensor", cls: type = SensorSpec):
    """The scenario's ``sensor`` section (or, with ``cls``, another spec with a ``delay``)
    validated: types, ranges, delays on the physics grid."""
    spec = from_dict(cls, data, where)
    delay_steps(f"{where}.delay", spec.delay, dt_physics)
    return spec


# ---- the sensor's tick, written once --------------------------------------------------
# Plain functions over arrays in the subset of Python that numba compiles: the Sensor
# class below calls them as they are (the generic loop), the compiled kernels call their
# jitted versions (mjdob/kernels), so both loops run the same operations in the same order.
class SensorArrays(NamedTuple):
    """A sensor's numbers and state as arrays (per member, stacked, in a kernel).

    buf: (size, p) true outputs of the last ``size`` physics steps (size 0: no delay);
    steps: (p,) int64 delay in physics steps; want: (substeps,) bool, the physics steps
    within a tick whose output a delayed channel reads; last: (p,) the last delivered
    sample; flags: (4,) bool, whether bias, outliers, quantization, dropout are on."""

    bias: np.ndarray
    quantum: np.ndarray
    dropout: np.ndarray
    outlier_prob: np.ndarray
    outlier_size: np.ndarray
    steps: np.ndarray
    buf: np.ndarray
    want: np.ndarray
    last: np.ndarray
    flags: np.ndarray


#: SensorArrays.flags columns
HAS_BIAS, HAS_OUTLIER, HAS_QUANTUM, HAS_DROPOUT = 0, 1, 2, 3


def sensor_store(buf, n, y_true):
    """Keep the true output of physics step ``n`` (a ring of the last ``size`` steps)."""
    row = n % buf.shape[0]
    for i in range(buf.shape[1]):
        buf[row, i] = y_true[i]


def sensor_wants(want, buf, n):
    """Whether the true output after physics step ``n`` must be stored."""
    return buf.shape[0] > 0 and want[n % want.shape[0]]


def sensor_delay_bias(steps, buf, bias, flags, n, y_true, y):
    """``y = y_true(n - steps_i) + bias_i`` at tick step ``n`` (before t = delay: y(0))."""
    size = buf.shape[0]
    if size:
        for i in range(y.shape[0]):          # sensor_store, inline (a plain function
            buf[n % size, i] = y_true[i]     # cannot call another one once jitted)
        for i in range(y.shape[0]):
            y[i] = buf[max(n - steps[i], 0) % size, i]
    else:
        for i in range(y.shape[0]):
            y[i] = y_true[i]
    if flags[HAS_BIAS]:
        for i in range(y.shape[0]):
            y[i] = y[i] + bias[i]


def sensor_sample(outlier_prob, outlier_size, quantum, dropout, flags, last, draws, k, y):
    """Outliers, quantization and the dropout hold of tick ``k``'s sample ``y`` (in
    place); ``draws`` (3, p): the tick's uniforms (dropout, outlier, sign)."""
    for i in range(y.shape[0]):
        if flags[HAS_OUTLIER]:
            spike = -outlier_size[i] if draws[2, i] < 0.5 else outlier_size[i]
            y[i] = y[i] + (spike if draws[1, i] < outlier_prob[i] else 0.0)
        if flags[HAS_QUANTUM] and quantum[i] > 0:
            y[i] = quantum[i] * np.rint(y[i] / quantum[i])
        if flags[HAS_DROPOUT] and k > 0 and draws[0, i] < dropout[i]:
            y[i] = last[i]
        last[i] = y[i]


class Sensor:
    """The sensor of one run (see the module docstring). Built by :func:`build_sensor`.

    The loop calls, at tick k with physics step n = k * substeps:
    ``y = sensor.before_noise(n, plant.measure())``, adds the noise, then
    ``y = sensor.after_noise(k, y)``; and after each physics step n that
    ``sensor.wants(n)``, ``sensor.store(n, plant.measure())``. The arithmetic is the
    module's tick functions (:func:`sensor_delay_bias`, :func:`sensor_sample`); its
    numbers and state are :attr:`arrays`.
    """

    def __init__(self, spec: SensorSpec, labels, dt_physics: float, substeps: int,
                 rng: np.random.Generator):
        f = "sensor."
        bias = per_channel(spec.bias, labels, f + "bias")
        quantum = per_channel(spec.quantum, labels, f + "quantum")
        dropout = per_channel(spec.dropout, labels, f + "dropout", "probabilities")
        outlier_prob = per_channel(spec.outlier_prob, labels, f + "outlier_prob",
                                   "probabilities")
        outlier_size = per_channel(spec.outlier_size, labels, f + "outlier_size")
        delays = per_channel(spec.delay, labels, f + "delay", "delays")
        steps = np.asarray(delay_steps(f + "delay", delays, dt_physics), dtype=np.int64)
        self.rng, self.p, self.sub = rng, len(labels), substeps
        #: whether a tick draws its three uniforms per channel (see the module docstring)
        self.random = bool(dropout.any() or outlier_prob.any())
        size = int(steps.max()) + 1 if steps.any() else 0
        # offsets within a tick of the physics steps a delayed channel reads (0: the tick)
        want = np.zeros(substeps, dtype=bool)
        if size:
            want[np.unique((-steps) % substeps)] = True
        want[0] = False   # stored by before_noise
        flags = np.array([bias.any(), self.random and outlier_prob.any(), quantum.any(),
                          self.random and dropout.any()])
        self.arrays = SensorArrays(bias, quantum, dropout, outlier_prob, outlier_size, steps,
                                   np.zeros((size, self.p)), want, np.zeros(self.p), flags)
        self._no_draws = np.zeros((3, self.p))
        self.last: np.ndarray | None = None

    def wants(self, n: int) -> bool:
        """Whether the true output after physics step n must be stored."""
        a = self.arrays
        return bool(sensor_wants(a.want, a.buf, n))

    def store(self, n: int, y_true: np.ndarray) -> None:
        sensor_store(self.arrays.buf, n, y_true)

    def before_noise(self, n: int, y_true: np.ndarray) -> np.ndarray:
        """Delay and bias of the output at physics step n (a tick)."""
        a, y = self.arrays, np.empty(self.p)
        sensor_delay_bias(a.steps, a.buf, a.bias, a.flags, n, np.asarray(y_true, float), y)
        return y

    def after_noise(self, k: int, y: np.ndarray) -> np.ndarray:
        """Outliers, quantization and the dropout hold of tick k's sample."""
        a = self.arrays
        draws = self.rng.random((3, self.p)) if self.random else self._no_draws
        y = np.array(y, dtype=float)
        sensor_sample(a.outlier_prob, a.outlier_size, a.quantum, a.dropout, a.flags, a.last,
                      draws, k, y)
        self.last = y
        return y


def build_sensor(spec: SensorSpec, plant, dt_physics: float, substeps: int,
                 rng: np.random.Generator) -> Sensor | None:
    """The run's :class:`Sensor`, or None for the ideal sensor (the loop then runs exactly
    as before sensors existed)."""
    if not spec.active:
        return None
    return Sensor(spec, plant.output_signals.labels, dt_physics, substeps, rng)


def _units(plant, attr: str, per_s: bool = False) -> str:
    """``label unit, ...`` of the plant class's signals (empty when it has none)."""
    sig = getattr(plant, attr, None)
    pairs = zip(getattr(sig, "labels", ()), getattr(sig, "units", ()))
    return ", ".join(f"{lab} {unit}/s" if per_s else f"{lab} {unit}" for lab, unit in pairs)


def toml_notes(plant) -> dict[str, str]:
    """Unit comments of the ``[sensor]`` and ``[actuator]`` keys for ``mjdob show``
    (``plant``: the plant kind's builder; its class's signals give the units)."""
    out_u, in_u = _units(plant, "output_signals"), _units(plant, "input_signals")
    notes = {"sensor.delay": "s", "actuator.delay": "s",
             "sensor.dropout": "probability per sample",
             "sensor.outlier_prob": "probability per sample",
             "actuator.rate": _units(plant, "input_signals", per_s=True)}
    for key in ("bias", "quantum", "outlier_size"):
        notes[f"sensor.{key}"] = out_u
    for key in ("low", "high"):
        notes[f"actuator.{key}"] = in_u
    return notes
