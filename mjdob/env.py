"""A step API over the generic closed loop: ``reset`` / ``step`` as in safe-control-gym,
realworldrl_suite or BOPTEST, with the truth/belief boundary of :mod:`mjdob.sim` unchanged.

:class:`Env` builds its run with :func:`mjdob.sim.build` and steps :class:`mjdob.sim.Loop`,
the very tick :func:`mjdob.run` takes with ``engine="numpy"``: only the controller is
replaced by the caller's input. Every tick k (t_k = k * dt_control)::

    obs_k, info_k          = measurement y_k (sensor model and noise applied), and
                             t_k, the scenario's observer estimate, the reference and,
                             under "truth", the plant's true values for evaluation
    step(u_k)              u_k clipped to the input limits, held over one control period
                           (the observer gets it at the next tick, as in run)

The observation is what a controller may use; ``info["truth"]`` is not (a controller fed
from it would cross the boundary that tests/test_boundary.py guards). ``reward`` is minus
the squared tracking error of the true controlled outputs, ``-||z_k - y_ref(t_k)||^2``,
an evaluation, not something a controller sees. A step whose plant diverges ends the
episode (``terminated``); the horizon ends it with ``truncated``. :meth:`Env.result` gives
the ticks done as a :class:`~mjdob.results.Result`, row for row the one ``run`` records.

:mod:`mjdob.gym_env` wraps it as a ``gymnasium.Env`` (extra ``mjdob[gym]``).
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .errors import ConfigError
from .scenario import Scenario
from .signals import ControlOutput

__all__ = ["Env"]


class Env:
    """One scenario's closed loop, stepped by the caller's inputs.

    Parameters
    ----------
    scenario : Scenario
        The run to step (plant, mismatch, disturbances, sensor, actuator, observer,
        reference). Its controller is not used (it is built, so that its configuration
        is checked as in ``run``): the inputs come from :meth:`step`, and the result
        has no controller records (``plan``, ``deviation``; ``event`` stays 0).
    max_memory : int or str, optional
        As for :func:`mjdob.run`.

    Attributes
    ----------
    dt : float
        The control period, s: one :meth:`step`.
    signals : dict of str to Signals
        Labels and units of the observation (``"y"``), the input (``"u"``) and every
        array in ``info`` (``"w_hat"``, ``"x_hat"``, ``"y_ref"``, truth ``"x"``, ``"z"``,
        ``"w"``, ``"d"``).
    u_low, u_high : (m,) arrays
        The plant's input limits (inputs are clipped to them, as in ``run``).
    """

    def __init__(self, scenario: Scenario, max_memory=None):
        if not isinstance(scenario, Scenario):
            raise ConfigError(f"scenario: expected a mjdob.Scenario, got a "
                              f"{type(scenario).__name__} (use mjdob.get_scenario or "
                              "mjdob.from_spec)")
        self.scenario, self.max_memory = scenario, max_memory
        self.dt = scenario.dt_control
        self._loop = self._ticks = self._parts = None
        self._build(scenario)   # the signals and limits, before any reset
        self.close()
        self._loop = None

    # ---- the loop --------------------------------------------------------------------
    def _build(self, scenario: Scenario) -> None:
        from .sim import Loop, build
        self.close()
        self._parts = build(scenario, self.max_memory)
        # the inputs come from step(): no controller, so none of its own records (an
        # event controller's plan and deviation would be columns of zeros)
        self._parts.controller = None
        self._loop = Loop(scenario, self._parts)
        self.signals = self._loop.signals
        plant = self._parts.plant
        self.u_low = np.asarray(plant.input_low, float) * np.ones(len(plant.input_signals))
        self.u_high = np.asarray(plant.input_high, float) * np.ones(len(plant.input_signals))
        self._tick = None
        self._u = np.zeros(len(plant.input_signals))

    def _advance(self, out: ControlOutput | None):
        """Next tick of the loop (its first with ``out`` None); None once it has ended."""
        with np.errstate(all="raise"):
            try:
                return next(self._ticks) if out is None else self._ticks.send(out)
            except StopIteration:
                return None

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start the run again at t = 0.

        Parameters
        ----------
        seed : int, optional
            The scenario's ``seed`` for this episode (disturbance, noise and sensor
            streams); default: the scenario's own.
        options : dict, optional
            Unused (gymnasium's signature).

        Returns
        -------
        obs : (p,) array
            The measurement y_0, units ``signals["y"].units``.
        info : dict
            See :meth:`step`.
        """
        sc = self.scenario
        if seed is not None:
            sc = dataclasses.replace(sc, seed=seed)   # checked by Scenario
        self._build(sc)
        self._ticks = self._loop.ticks()
        self._tick = self._advance(None)
        if self._tick is None:
            raise ConfigError(f"reset: the run failed before its first tick: "
                              f"{self._loop.failure}")
        return self._tick[2].copy(), self._info()

    def step(self, u):
        """Apply ``u`` over one control period and measure again.

        Parameters
        ----------
        u : (m,) array_like
            The input, units ``signals["u"].units``; clipped to ``[u_low, u_high]``.

        Returns
        -------
        obs : (p,) array
            The next measurement (the last one again once the episode has ended).
        reward : float
            ``-||z - y_ref||^2`` at the tick ``u`` was applied from (true outputs).
        terminated : bool
            The plant diverged or failed (``info["failure"]`` says how).
        truncated : bool
            The horizon is reached: this observation is the run's last tick.
        info : dict
            ``t`` (s); ``estimate``: ``w_hat`` (w, w', ... as recorded) and ``x_hat``;
            ``reference``: ``y_ref``; ``truth`` (for evaluation only): ``x``, ``z`` and,
            without drift or state-dependent disturbances, ``w`` and ``d``. Each a
            :class:`~mjdob.results.LabelledArray` (``info["truth"]["x"]["x1"]``, its
            ``labels`` and ``units``; the same as :attr:`signals`).
        """
        if self._tick is None:
            raise ConfigError("step: call reset() first (or again: the episode has ended)")
        if self._tick[0] == self._loop.n_ticks - 1:
            raise ConfigError("step: the episode reached its horizon (truncated); call "
                              "reset() to start again, or result() for the record")
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.shape != self._u.shape:
            raise ConfigError(f"step: u has {u.size} values; the plant has "
                              f"{self._u.size} inputs ({', '.join(self.signals['u'].labels)})")
        info0 = self._info()
        reward = -float(np.sum((info0["truth"]["z"] - info0["reference"]["y_ref"]) ** 2))
        self._u = u.copy()
        last_obs = self._tick[2]
        self._tick = self._advance(ControlOutput(u))
        if self._tick is None:       # failed at this tick (the final tick is never sent)
            info = dict(info0, failure=self._loop.failure)
            return last_obs.copy(), reward, True, False, info
        truncated = self._tick[0] == self._loop.n_ticks - 1
        return self._tick[2].copy(), reward, False, bool(truncated), self._info()

    def _info(self) -> dict[str, Any]:
        k, t, y, est = self._tick
        parts = self._parts
        plant, dist = parts.plant, parts.disturbances
        truth = {"x": plant.state(), "z": plant.controlled()}
        if parts.live is None:   # drift / state terms act inside the physics step only
            D = dist.block(k * self.scenario.substeps, 1)[0]
            truth["d"] = D
            truth["w"] = plant.nominal_disturbance(dist.split(D))
        x_hat = est.x if est.x is not None else np.zeros(0)
        return {"t": float(t),
                "estimate": {"w_hat": self._labelled("w_hat", est.flat()),
                             "x_hat": self._labelled("x_hat", x_hat)},
                "reference": {"y_ref": self._labelled("y_ref", parts.reference(t))},
                "truth": {key: self._labelled(key, v) for key, v in truth.items()}}

    def _labelled(self, key: str, values):
        """A copy of ``values`` labelled with the signals of ``key`` (``v["x1"]``)."""
        from .results import LabelledArray
        sig = self.signals[key]
        return LabelledArray(np.array(values, dtype=float).reshape(-1), sig.labels, sig.units)

    def result(self, final_u=None):
        """The ticks done so far as a :class:`~mjdob.results.Result`.

        Parameters
        ----------
        final_u : (m,) array_like, optional
            At the horizon, the input recorded at the last tick (``run`` records the
            controller's, which no physics step uses); default: the last one applied.
        """
        if self._parts is None or self._ticks is None:
            raise ConfigError("result: call reset() and step() first")
        if self._tick is not None and self._tick[0] == self._loop.n_ticks - 1:
            u = self._u if final_u is None else np.asarray(final_u, float).reshape(-1)
            self._tick = self._advance(ControlOutput(u))
        from .sim import finish
        return finish(self._loop.result(), self._parts)

    def close(self) -> None:
        """Free the plant (the MuJoCo model); :meth:`reset` builds it again."""
        if self._parts is not None:
            self._parts.plant.close()
            self._parts = None

    def __repr__(self) -> str:
        return (f"mjdob.Env({self.scenario.name!r}, dt={self.dt:g} s, "
                f"obs {', '.join(self.signals['y'].labels)}; "
                f"u {', '.join(self.signals['u'].labels)})")
