"""A double integrator registered as plant kind ``toy`` for loop tests with exact answers.

x1' = x2, x2' = u + w; full state measured; exact zero-order-hold integration, so the
recorded states can be checked against closed-form sampled-data formulas.
"""
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mjdob.errors import PlantFailure
from mjdob.plants.base import Channel, NominalModel, Plant, Signals
from mjdob.registry import Component, PlantKind, register_plant

STATE = Signals(("x1", "x2"), ("m", "m/s"))


@dataclass(frozen=True)
class ToyParams:
    gain: float = 1.0           # plant input gain (mismatch target)
    x0: tuple[float, float] = (1.0, 0.0)
    limit: float = 1e3          # |x1| beyond this is a failure (a 'touchdown')
    u_max: float = 1e9


class ToyModel(NominalModel):
    state, inputs, disturbance = STATE, Signals(("u",), ("N",)), Signals(("w",), ("N",))

    def __init__(self, p):
        self.p = p
        self.g2 = np.array([[0.0], [1.0]])

    def dynamics(self, x, u, w):
        return np.array([x[1], self.p.gain * u[0] + w[0]])

    def flat_outputs(self, x, est):
        return [np.array([x[0], x[1]])]

    def flat_input(self, x, v, est):
        return np.array([(v[0] - est.w[0]) / self.p.gain])


class ToyPlant(Plant):
    state_signals = STATE
    output_signals = STATE
    input_signals = Signals(("u",), ("N",))
    controlled_signals = Signals(("x1",), ("m",))
    channels = (Channel("force", Signals(("F",), ("N",))),)

    def __init__(self, p, dt):
        self.p, self.dt, self._p0 = p, dt, p
        self.input_low, self.input_high = np.array([-p.u_max]), np.array([p.u_max])
        self.reset()

    def set_true_params(self, p):
        """Drift (kind toy_compiled only: ToyParams lists nothing in DRIFTING)."""
        self.p = p

    def reset(self):
        self.p = self._p0       # the built parameters (drift changes them mid-run)
        self.x = np.array(self.p.x0, float)
        self.k = 0

    @property
    def time(self):
        return self.k * self.dt

    def step(self, u, d):
        a = self.p.gain * u[0] + d["force"][0]
        h = self.dt
        self.x = np.array([self.x[0] + h * self.x[1] + 0.5 * a * h * h, self.x[1] + a * h])
        self.k += 1
        if abs(self.x[0]) > self.p.limit:
            raise PlantFailure(f"|x1| exceeded {self.p.limit} at t = {self.time:.4g} s")

    def state(self):
        return self.x.copy()

    def measure(self):
        return self.x.copy()

    def controlled(self):
        return self.x[:1].copy()

    def nominal_disturbance(self, d):
        return d["force"]


@dataclass(frozen=True)
class ToyControl:
    poles: tuple[float, ...] = (-1.0, -2.0)
    use_estimate: str = "continuous"


@dataclass(frozen=True)
class ToyRef:
    value: float = 0.0


def _controller(params, nominal, reference):
    from mjdob.controllers.flatness import FeedbackLinearization, gains_from_poles
    return FeedbackLinearization(nominal, reference, [gains_from_poles("poles", params.poles)],
                                 params.use_estimate, lambda y, est: y)


def _reference(params):
    from mjdob.references import Constant
    return Constant((params.value,))


register_plant(PlantKind("toy", ToyParams, plant=ToyPlant, nominal=ToyModel,
                         controllers={"fl": Component(ToyControl, _controller)},
                         references={"constant": Component(ToyRef, _reference)}))


# ---- the same plant's compiled ticks (mjdob/plants/compiled.py): kind "toy_compiled" ----
@dataclass(frozen=True)
class ToyCompiledParams(ToyParams):
    """ToyParams whose gain may drift during a run (mjdob/drift.py)."""

    DRIFTING: ClassVar[dict[str, str]] = {"gain": ""}


# true record (gain, limit); nominal record (gain,)
def toy_step(tp, x, u, w, h, fail):
    """ToyPlant.step: exact zero-order hold over h, with the same operations in order."""
    a = tp[0] * u[0] + w[0]
    x0 = x[0] + h * x[1] + 0.5 * a * h * h
    x[1] = x[1] + a * h
    x[0] = x0
    if abs(x[0]) > tp[1]:
        fail[0] = 1.0


def toy_outputs(tp, x, y, z):
    y[0], y[1] = x[0], x[1]
    z[0] = x[0]


def toy_applied(tp, d, w):
    w[0] = d[0]


def toy_drift(np_, x, u, f):
    """ToyModel.dynamics(x, u, 0)."""
    f[0] = x[1]
    f[1] = np_[0] * u[0] + 0.0


def toy_state_from(np_, y, w, xh, x):
    x[0], x[1] = y[0], y[1]


def toy_flat_outputs(np_, x, w, Y):
    Y[0], Y[1] = x[0], x[1]


def toy_flat_input(np_, x, v, w, u):
    u[0] = (v[0] - w[0]) / np_[0]


def _truth_record(plant):
    return np.array([plant.p.gain, plant.p.limit]), np.array(plant.p.x0, float)


def _failure_text(tp, x, t):
    return f"|x1| exceeded {tp[1]} at t = {t:.4g} s"


def compiled_ticks():
    from mjdob.plants.compiled import BeliefTicks, CompiledPlant, TruthTicks
    return CompiledPlant(
        TruthTicks(toy_step, toy_outputs, toy_applied, _truth_record, _failure_text,
                   fields=("gain", "limit")),
        BeliefTicks(toy_drift, toy_state_from, toy_flat_outputs, toy_flat_input,
                    lambda nominal: np.array([nominal.p.gain])),
        controllers=("fl",))


register_plant(PlantKind("toy_compiled", ToyCompiledParams, plant=ToyPlant, nominal=ToyModel,
                         controllers={"fl": Component(ToyControl, _controller)},
                         references={"constant": Component(ToyRef, _reference)},
                         compiled=compiled_ticks()))


def toy_spec(**changes):
    spec = {"name": "toy", "plant": "toy", "params": {},
            "controller": {"type": "fl"}, "reference": {"type": "constant"},
            "observer": {"type": "bdo", "poles": [-20.0], "order": 1},
            "horizon": 2.0, "dt_control": 0.01, "dt_physics": 0.001, "seed": 3}
    spec.update(changes)
    return spec
