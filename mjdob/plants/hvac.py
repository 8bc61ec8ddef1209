"""One-zone HVAC, paper Sec. 4.1, eq. (21) with Table 2 — an ODE side model (no MJCF).

All quantities SI: time s, temperatures °C, mass flow kg/s, heat capacities J/K, thermal
resistances K/W, the load ``w`` in K/s (the paper's units are kWh, h, kg/h and K/h; see
the reading notes for the conversion).

State ``x = (x1, x2)``: zone air and thermal mass (walls, furniture) temperatures.
Only ``x1`` is measured. Input ``u``: supply air mass flow, ``0 <= u <= u_max``.
Flat output ``y = x2`` (eq. (18) controls it; ``x1 = y + C2 R y'``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import ConfigError
from ..integrate import rk4_step
from ..registry import Component, PlantKind, register_plant
from ..signals import (Channel, Estimate, ExtendedSystem, NominalModel, Signals, col, cols,
                       stack_last)
from .base import Plant
from .hvac_ticks import HVAC_TICKS

HOUR = 3600.0


@dataclass(frozen=True)
class HVACParams:
    """Table 2 in SI. ``x0`` is the initial (x1, x2) in °C."""

    cp: float = 1011.6            # J/(kg K)  (0.000281 kWh/(kg K))
    C1: float = 9900.0            # J/K       (0.00275 kWh/K)
    C2: float = 6.7584e6          # J/K       (1.87733 kWh/K)
    R: float = 2.08e-3            # K/W       (2.08 K/kW)
    Ro: float = 1.1849e-2         # K/W       (11.849 K/kW)
    Ts: float = 17.0              # °C supply air
    To: float = 27.0              # °C outside air
    u_max: float = 5000.0 / HOUR  # kg/s      (5000 kg/h)
    x0: tuple[float, float] = (27.0, 27.0)
    #: what may drift during a run (docs/DRIFT.md), with units. Not u_max (the actuator
    #: limit is fixed per run) nor Ts, To (degC: a relative change has no physical
    #: meaning; a changing outside temperature is a load term on w)
    DRIFTING: ClassVar[dict[str, str]] = {"cp": "J/(kg K)", "C1": "J/K", "C2": "J/K",
                                          "R": "K/W", "Ro": "K/W"}

    def validate(self, where):
        for name in ("cp", "C1", "C2", "R", "Ro", "u_max"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{where}.{name}: must be > 0, got {getattr(self, name)}")


STATE = Signals(("x1", "x2"), ("degC", "degC"))
INPUT = Signals(("u",), ("kg/s",))
LOAD = Signals(("w",), ("K/s",))


def rhs(p: HVACParams, x1, x2, u, w):
    """Eq. (21): ``(x1', x2')`` in K/s; floats or arrays that broadcast (x1, x2 in degC,
    u in kg/s, w in K/s, parameters scalars or ``(B,)`` arrays)."""
    dx1 = (p.cp / p.C1 * (p.Ts - x1) * u + (x2 - x1) / (p.C1 * p.R)
           + (p.To - x1) / (p.C1 * p.Ro) + w)
    return dx1, (x1 - x2) / (p.C2 * p.R)


class HVACModel(NominalModel):
    """Eq. (21) with nominal parameters; extended system (22) for the ESO; flatness maps.

    Every method takes one run ``(n,)`` or a batch ``(B, n)``; a model stacked with
    :meth:`~mjdob.signals.NominalModel.stack` has ``(B,)`` parameters.
    """

    state, inputs, disturbance = STATE, INPUT, LOAD
    batchable = True

    def __init__(self, p: HVACParams):
        self.p = p
        self.g2 = np.array([[1.0], [0.0]])

    def dynamics(self, x, u, w):
        """Eq. (21).

        Parameters
        ----------
        x : (..., 2) array
            (x1, x2), degC.
        u : (..., 1) array
            Supply air mass flow, kg/s.
        w : (..., 1) array
            Thermal load, K/s.

        Returns
        -------
        (..., 2) array
            (x1', x2'), K/s.
        """
        x1, x2 = cols(x)
        return stack_last(*rhs(self.p, x1, x2, col(u, 0), col(w, 0)))

    def extended_system(self, order: int = 1) -> ExtendedSystem:
        """Eq. (22) (order 1: ``x3 = w``), or with ``w, w', ..`` chained for higher order.

        ``A`` is (N, N) (``(B, N, N)`` for stacked parameters), ``C`` (1, N); ``g(y, u)``
        takes (..., 1) and (..., 1) and gives (..., N), N = 2 + order.
        """
        p = self.p
        N = 2 + order
        batch = np.shape(p.C1)
        A = np.zeros(batch + (N, N))
        A[..., 0, 0] = -1 / (p.C1 * p.R) - 1 / (p.C1 * p.Ro)
        A[..., 0, 1] = 1 / (p.C1 * p.R)
        A[..., 0, 2] = 1.0
        A[..., 1, 0] = 1 / (p.C2 * p.R)
        A[..., 1, 1] = -1 / (p.C2 * p.R)
        for i in range(2, N - 1):
            A[..., i, i + 1] = 1.0
        C = np.zeros(batch + (1, N))
        C[..., 0, 0] = 1.0
        a, b = p.cp / p.C1, p.To / (p.C1 * p.Ro)

        def g(y, u):
            v = a * (p.Ts - col(y, 0)) * col(u, 0) + b
            out = np.zeros(np.shape(v) + (N,))
            out[..., 0] = v
            return out

        labels = ("x1", "x2", "w") + tuple("w" + "'" * i for i in range(1, order))
        units = ("degC", "degC", "K/s") + tuple(f"K/s^{i + 1}" for i in range(1, order))
        return ExtendedSystem(A, C, g, 2, 1, order, Signals(labels, units), model=self)

    # flatness maps for eq. (18), y = x2
    def flat_outputs(self, x, est: Estimate):
        """``[(y, y')]`` with ``y = x2``: one (..., 2) array (degC, K/s)."""
        p = self.p
        x1, x2 = cols(x)
        return [stack_last(x2, (x1 - x2) / (p.C2 * p.R))]

    def input_gain(self, x1, gain_scale=1.0, min_dT=0.0):
        """The input gain b of (21) that the flatness map divides by: ``cp / C1 (Ts - x1)``
        (1/(kg s) K), or with the controller's design settings (HVACFlatnessParams)
        ``gain_scale cp / C1 min(Ts - x1, -min_dT)`` where ``min_dT > 0``: at least
        ``min_dT`` K of cooling difference is assumed, so that b keeps its sign when the
        zone air nears the believed supply temperature (the true one may be colder).
        ``gain_scale``, ``min_dT``: floats or ``(B,)`` arrays; the defaults give the
        paper's map bit for bit."""
        p = self.p
        d = p.Ts - x1
        if np.any(np.asarray(min_dT) > 0):
            d = np.where(np.asarray(min_dT) > 0, np.minimum(d, -np.asarray(min_dT)), d)
            d = float(d) if np.ndim(d) == 0 else d
        gain = p.cp / p.C1 * d
        if np.any(np.asarray(gain_scale) != 1.0):
            gain = gain * gain_scale
            gain = float(gain) if np.ndim(gain) == 0 else gain
        return gain

    def flat_input(self, x, v, est: Estimate, gain_scale=1.0, min_dT=0.0):
        """u with y'' = v: x1' = C2 R v + y' (from x1 = y + C2 R y'), then solve (21) for u.

        Near ``x1 = Ts`` the supply air has no effect; the divisor is kept from crossing
        zero (the actuator limits then decide). ``gain_scale``, ``min_dT``: the design's
        input gain (:meth:`input_gain`).

        Parameters
        ----------
        x : (..., 2) array
            State, degC.
        v : (..., 1) array
            Asked y'' = x2'', K/s^2.
        est : Estimate
            ``est.w`` (..., 1), the load estimate in K/s.

        Returns
        -------
        (..., 1) array
            Supply air mass flow, kg/s (before the actuator limits).
        """
        p = self.p
        x1, x2 = cols(x)
        dy = (x1 - x2) / (p.C2 * p.R)
        dx1 = p.C2 * p.R * col(v, 0) + dy
        rest = (x2 - x1) / (p.C1 * p.R) + (p.To - x1) / (p.C1 * p.Ro) + col(est.w, 0)
        gain = self.input_gain(x1, gain_scale, min_dT)
        if isinstance(gain, float):
            if abs(gain) < 1e-9:
                gain = -1e-9
        else:
            gain = np.where(np.abs(gain) < 1e-9, -1e-9, gain)
        return stack_last((dx1 - rest) / gain)


class HVACPlant(Plant):
    """Eq. (21) with the true parameters, RK4 over each step (``u`` and ``w`` held)."""

    state_signals = STATE
    output_signals = Signals(("x1",), ("degC",))
    input_signals = INPUT
    controlled_signals = Signals(("x2",), ("degC",))
    channels = (Channel("w", LOAD),)
    # A room beyond +-200 degC is a diverged simulation, not a building.
    state_bound = np.array([200.0, 200.0])

    def __init__(self, p: HVACParams, dt: float):
        self.p, self.dt, self._p0 = p, dt, p
        self.input_low = np.array([0.0])
        self.input_high = np.array([p.u_max])
        self.reset()

    def set_true_params(self, p: HVACParams) -> None:
        """Change the true parameters mid-run (drift): the next steps integrate eq. (21)
        with them; ``reset`` returns to the built ones."""
        self.p = p

    def reset(self):
        self.p = self._p0
        self.x1, self.x2 = self.p.x0
        self.t = 0.0
        self.k = 0

    @property
    def time(self):
        return self.t

    def _rhs(self, x, u, w):
        x1, x2 = x
        return np.array(rhs(self.p, x1, x2, u, w))

    def step(self, u, d):
        x = rk4_step(self._rhs, np.array([self.x1, self.x2]), self.dt, float(u[0]),
                     float(d["w"][0]))
        self.x1, self.x2 = float(x[0]), float(x[1])
        self.k += 1
        self.t = self.k * self.dt

    def state(self):
        return np.array([self.x1, self.x2])

    def measure(self):
        return np.array([self.x1])

    def controlled(self):
        return np.array([self.x2])

    def nominal_disturbance(self, d):
        return d["w"]


# ---- registration ----------------------------------------------------------------------
@dataclass(frozen=True)
class HVACFlatnessParams:
    """Eq. (18) on y = x2. poles: error poles in 1/s (paper: (s + 2)^2 in 1/h).
    use_estimate: none or continuous."""

    poles: tuple[float, ...] = (-2.0 / HOUR, -2.0 / HOUR)
    use_estimate: str = "continuous"
    #: the design's input-gain factor: (18) divides by gain_scale cp/C1 (Ts - x1). Above 1
    #: the map assumes more cooling per kg than the nominal model (the ESO's load estimate
    #: takes up the rest); with a fast ESO, a true gain above about twice the assumed one
    #: makes the loop oscillate between the input limits (docs/TUNING.md)
    gain_scale: float = 1.0
    #: the least supply-to-zone temperature difference the map assumes, K (0: none, the
    #: paper's map): near x1 = Ts the nominal gain vanishes and changes sign, although a
    #: colder true supply air still cools
    min_dT: float = 0.0

    def validate(self, where):
        if len(self.poles) != 2:
            raise ConfigError(f"{where}.poles: y = x2 has relative degree 2, so 2 poles are "
                              f"needed, got {len(self.poles)}")
        if not (math.isfinite(self.gain_scale) and self.gain_scale > 0):
            raise ConfigError(f"{where}.gain_scale: must be a finite number > 0, got "
                              f"{self.gain_scale}")
        if not (math.isfinite(self.min_dT) and self.min_dT >= 0):
            raise ConfigError(f"{where}.min_dT: must be a finite number >= 0 K, got "
                              f"{self.min_dT}")


@dataclass(frozen=True)
class HVACQuinticParams:
    """Reference for x2: quintic from ``start`` to ``end`` °C over ``duration`` s, then held."""

    start: float = 27.0
    end: float = 20.0
    duration: float = 10 * HOUR

    def validate(self, where):
        if self.duration <= 0:
            raise ConfigError(f"{where}.duration: must be > 0 s, got {self.duration}")


def _state_from(y, est: Estimate):
    # Room air x1 is measured; walls x2 come from the ESO, as a building controller would.
    return stack_last(col(y, 0), col(est.x, 1))


def _build_controller(params, nominal, reference):
    from ..controllers.flatness import FeedbackLinearization, gains_from_poles
    from ..controllers.hvac_flatness import HVACFlatness
    q = gains_from_poles("controller.poles", params.poles)
    if params.gain_scale == 1.0 and params.min_dT == 0.0:   # the paper's map
        return FeedbackLinearization(nominal, reference, [q], params.use_estimate, _state_from)
    return HVACFlatness(nominal, reference, [q], params.use_estimate, _state_from,
                        params.gain_scale, params.min_dT)


def _build_reference(params):
    from ..references import Quintic
    return Quintic(params.start, params.end, params.duration)


def check(scenario) -> None:
    """The flatness controller takes x2 from the ESO's state estimate: refuse other
    observers before anything is built."""
    if scenario.controller_type == "flatness" and scenario.observer.type != "eso":
        raise ConfigError("observer.type: the HVAC flatness controller needs the ESO ('eso'): "
                          "x2 is not measured and is taken from the ESO's state estimate; "
                          "use controller.use_estimate = 'none' to ignore the load estimate")


def _view(result, model, qpos_fn, speed, fps, max_frames):
    from ..viz.view_hvac import hvac_view  # lazily: importing a plant must not load meshcat
    return hvac_view(result, model, qpos_fn, speed, fps, max_frames)


def _sampling_value(res) -> float:
    """h*'s specification (mjdob.sampling): the last 8 h's max |x1 - 20 degC|."""
    t = res.t
    last = t >= t[-1] - 8 * 3600.0
    return float(np.max(np.abs(res.column("x", "x1")[last] - 20.0)))


def _register():
    from ..kpis import hvac_kpis
    from ..sampling import SamplingSpec
    register_plant(PlantKind(
        "hvac", HVACParams, plant=HVACPlant, nominal=HVACModel,
        controllers={"flatness": Component(HVACFlatnessParams, _build_controller,
                                           "feedback linearization (18) on y = x2")},
        references={"quintic": Component(HVACQuinticParams, _build_reference,
                                         "rest-to-rest quintic for x2")},
        doc="one-zone HVAC, eq. (21), ODE side model", check=check, view=_view,
        compiled=HVAC_TICKS,   # the composed loop, with MJDOB_COMPOSED=hvac
        # x2 within 0.5 K: comfort grade
        settling_bands={"x2": 0.5}, kpis=hvac_kpis,
        sampling=SamplingSpec(_sampling_value, 0.5, "last 8 h: max |x1 - 20| < 0.5 K", "K"),
        kernel="mjdob.kernels.hvac"))


_register()
