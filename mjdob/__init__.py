"""mjdob: disturbance observers and flatness-based control tested against real physics.

After Kaldmäe & Kotta (2020), "A brief tutorial overview of disturbance observers for
nonlinear systems: application to flatness-based control".
"""
from .version import __version__  # noqa: E402,F401

from typing import Any, Callable, Iterable  # noqa: E402

from .errors import ConfigError, PlantFailure, ResultError  # noqa: E402
from .registry import (Component, register_controller, register_observer,  # noqa: E402
                       register_reference)
from .env import Env  # noqa: E402
from .results import Result  # noqa: E402
from .scenario import (Scenario, apply_overrides, from_spec, load_toml,  # noqa: E402
                       save_toml, with_values)

# the built-in kinds register themselves: observers, then every plant module (through its
# scenario module); cheap, since no heavy dependency is imported at module level
from . import observers, scenarios  # noqa: E402,F401


def run(scenario: Scenario, progress: Callable[[int, int], None] | None = None,
        engine: str = "auto", max_memory: int | str | None = None,
        controller: Any = None) -> Result:
    """Run one scenario to its horizon in closed loop.

    Every control tick k (t_k = k * dt_control) the loop measures y_k, updates the
    observer, asks the controller for u_k (clipped to the plant's limits and held until
    t_{k+1}), records truth and estimate side by side, and steps the physics
    ``substeps`` times (see :mod:`mjdob.sim`).

    Parameters
    ----------
    scenario : Scenario
        What to run (:func:`get_scenario`, :func:`from_spec`, :func:`load_toml`).
    progress : callable ``(done, total) -> None``, optional
        Called about 100 times with ticks done and the total.
    engine : {"auto", "numpy"}
        ``auto``: a compiled kernel where one implements every component, else the
        generic loop (with a one-line notice saying why); ``numpy``: the generic loop,
        the reference the kernels are tested against.
    max_memory : int or str, optional
        Refuse a run estimated above this size (bytes or e.g. ``"16G"``; default
        ``$MJDOB_MAX_MEMORY`` or 4 GiB).
    controller : callable or python-control system, optional
        Replaces the scenario's controller: ``f(t, y, estimate, reference) -> u`` with
        ``t`` (s), ``y`` (p,), ``estimate`` an :class:`~mjdob.signals.Estimate`,
        ``reference`` the scenario's reference (``reference(t)`` (q,),
        ``reference.derivatives(t, r)`` (r+1, q)), ``u`` (m,); or a ``StateSpace`` /
        ``NonlinearIOSystem`` with inputs ``y`` [, ``y_ref`` [, ``w_hat``]], discrete at
        the control period or continuous (then discretized at it). See
        :mod:`mjdob.controllers.function`. Such runs take the generic loop.

    Returns
    -------
    Result
        Arrays of T recorded rows (``t`` (T,) s, ``x`` (T, n), ``y`` (T, p), ``u``
        (T, m), ``w`` / ``w_hat``, ``z`` / ``y_ref`` (T, q), ...; labels and units in
        ``result.signals``), status ``"ok"`` or ``"failed"`` (a diverging run keeps
        its record up to the failure) and labelled metrics.

    Examples
    --------
    >>> r = mjdob.run(mjdob.get_scenario("hvac-paper"))         # doctest: +SKIP
    >>> r.metrics["rms_tracking_error"]["x2"]                    # doctest: +SKIP
    """
    from .sim import run as _run
    return _run(scenario, progress, engine, max_memory, controller)


def run_batch(scenarios: Iterable[Scenario], *, engine: str = "auto",
              record_every: int | None = None, metrics_only: bool = False,
              progress: Callable[[int, int], None] | None = None,
              max_memory: int | str | None = None) -> list[Result]:
    """Run many scenarios, in lockstep groups (one compiled kernel call per group).

    Parameters
    ----------
    scenarios : iterable of Scenario
        The runs; members of one plant kind with the same grid share a group.
    engine : {"auto", "numpy"}
        As for :func:`run`.
    record_every : int, optional
        Keep every k-th controller tick (and the last) instead of each scenario's
        ``record_period``.
    metrics_only : bool
        Return status, failure and metrics only (the arrays have zero rows).
    progress : callable ``(done, total) -> None``, optional
        Called as members finish, with counts of member-ticks.
    max_memory : int or str, optional
        Refuse a member estimated above this size.

    Returns
    -------
    list of Result
        One per scenario, in order.
    """
    from .batch import run_batch as _run_batch
    return _run_batch(scenarios, engine=engine, record_every=record_every,
                      metrics_only=metrics_only, progress=progress, max_memory=max_memory)


def get_scenario(name: str) -> Scenario:
    """A named scenario from the registry.

    Parameters
    ----------
    name : str
        One of ``mjdob list`` (e.g. ``"hvac-paper"``, ``"amb-paper"``, ``"ucat-paper"``).

    Returns
    -------
    Scenario
        Frozen; change it with :func:`apply_overrides` or ``dataclasses.replace``.
    """
    from .scenarios import get
    return get(name)


def nominal_nlsys(scenario: Scenario, name: str | None = None):
    """The scenario's nominal model, eq. (1) ``x' = f(x) + g1(x) u + g2 w``, as a
    python-control ``NonlinearIOSystem`` (extra ``mjdob[control]``).

    Parameters
    ----------
    scenario : Scenario
        Its nominal parameters (never the true ones) make the model.
    name : str, optional
        The system's name; default the scenario's.

    Returns
    -------
    control.NonlinearIOSystem
        Continuous time; inputs ``u`` (m) then ``w`` (rho), states and outputs ``x`` (n),
        named by the model's signal labels.
    """
    from .iosys import nominal_nlsys as _nominal_nlsys
    return _nominal_nlsys(scenario, name)


def read_sweep(folder) -> "pandas.DataFrame":  # noqa: F821
    """A sweep folder's ``runs.csv`` as a pandas DataFrame (extra ``mjdob[notebook]``).

    Parameters
    ----------
    folder : str or path
        Written by ``mjdob sweep --out``.

    Returns
    -------
    pandas.DataFrame
        One row per run; ``df.attrs["units"]`` maps columns to units (factors, metrics)
        and ``df.attrs["sweep"]`` holds ``sweep.json``.
    """
    from .sweep_table import read_sweep as _read_sweep
    return _read_sweep(folder)


__all__ = ["Component", "ConfigError", "Env", "PlantFailure", "Result", "ResultError",
           "Scenario", "apply_overrides", "from_spec", "get_scenario", "load_toml",
           "nominal_nlsys", "read_sweep", "register_controller", "register_observer",
           "register_reference", "run", "run_batch", "save_toml", "with_values"]
