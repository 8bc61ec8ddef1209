"""mjdob: disturbance observers and flatness-based control tested against real physics.

After Kaldmäe & Kotta (2020), "A brief tutorial overview of disturbance observers for
nonlinear systems: application to flatness-based control".
"""
from .version import __version__  # noqa: E402,F401

from .errors import ConfigError, PlantFailure, ResultError  # noqa: E402
from .registry import (Component, register_controller, register_observer,  # noqa: E402
                       register_reference)
from .results import Result  # noqa: E402
from .scenario import Scenario, apply_overrides, from_spec, load_toml, save_toml  # noqa: E402

# the built-in kinds register themselves: observers, then every plant module (through its
# scenario module); cheap, since no heavy dependency is imported at module level
from . import observers, scenarios  # noqa: E402,F401


def run(scenario, progress=None, engine="auto", max_memory=None):
    """Run a :class:`Scenario` (see :func:`mjdob.sim.run`)."""
    from .sim import run as _run
    return _run(scenario, progress, engine, max_memory)


def run_batch(scenarios, **options):
    """Run many scenarios in lockstep groups (see :func:`mjdob.batch.run_batch`)."""
    from .batch import run_batch as _run_batch
    return _run_batch(scenarios, **options)


def get_scenario(name: str) -> Scenario:
    """A named scenario from the registry (see ``mjdob list``)."""
    from .scenarios import get
    return get(name)


__all__ = ["Component", "ConfigError", "PlantFailure", "Result", "ResultError", "Scenario",
           "apply_overrides", "from_spec", "get_scenario", "load_toml", "register_controller",
           "register_observer", "register_reference", "run", "run_batch", "save_toml"]
