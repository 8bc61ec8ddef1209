"""Observer conditioning: the command clipped to the limits the design knows.

A disturbance observer is updated with the input the loop sends (:mod:`mjdob.sim`). When
the actuator cannot deliver it, the missing thrust looks to the observer like a
disturbance, the estimate grows, the controller asks for more, and so on: windup through
the observer. The standard remedy (conditioning, Hanus et al. 1987; the observer-based
anti-windup of Astrom & Hagglund, *Advanced PID Control*, 2006, Sec. 3.5) is to compute the
input the actuator can give and to send that, so that the observer sees an input the
plant can actually take. Here the controller clips its own command to the NOMINAL range
``[-u_max, u_max]`` and rate ``du_max`` (design parameters, never the plant's true
limits)::

    c_k = clip(controller output, -u_max, u_max)
    c_k = c_{k-1} + clip(c_k - c_{k-1}, -du_max T_k, du_max T_k)     T_k = t_k - t_{k-1}

(at the first tick the rate does not act). ``c_k`` is what the loop sends and what the
observer gets at the next tick; an event-based inner controller also continues its plans
(eq. (20)) from ``c_k``. When the nominal limits are the true ones, the observer's input is
the plant's (up to delay), and the estimate carries only the true disturbance.
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..signals import Batchable, ControlOutput
from .base import Controller


class Conditioned(Batchable, Controller):
    """``inner`` with its command clipped to the nominal range and rate.

    Parameters
    ----------
    inner : Controller
    u_max : (m,) array
        Nominal range |u_i| <= u_max_i (input units; inf: none).
    du_max : (m,) array
        Nominal rate |u_i'| <= du_max_i (input units per s; inf: none).
    """

    _batched = ("inner", "u_max", "du_max", "u_prev", "t_prev")

    def __init__(self, inner: Controller, u_max, du_max):
        self.inner = inner
        self.u_max = np.asarray(u_max, float)
        self.du_max = np.asarray(du_max, float)
        if not (np.all(self.u_max > 0) and np.all(self.du_max > 0)):
            raise ConfigError(f"controller.u_max, du_max: every limit must be > 0, got "
                              f"{self.u_max.tolist()}, {self.du_max.tolist()}")

    def reset(self, t, y, est):
        self.inner.reset(t, y, est)
        self.u_prev, self.t_prev = None, float(t)

    def condition(self, t: float, u: np.ndarray) -> np.ndarray:
        """The command ``u`` (..., m) within the nominal range and rate at ``t``."""
        c = np.clip(u, -self.u_max, self.u_max)
        if self.u_prev is not None and np.any(np.isfinite(self.du_max)):
            step = self.du_max * (t - self.t_prev)
            c = self.u_prev + np.clip(c - self.u_prev, -step, step)
        return c

    def step(self, t, y, est):
        out = self.inner.step(t, y, est)
        c = self.condition(t, np.asarray(out.u, float))
        if hasattr(self.inner, "u_prev"):  # eq. (20) continues from the input sent
            self.inner.u_prev = c
        self.u_prev, self.t_prev = c, float(t)
        return ControlOutput(c, out.event, plan=out.plan, deviation=out.deviation)

    @property
    def recorded_signals(self):
        return dict(getattr(self.inner, "recorded_signals", None) or {})
