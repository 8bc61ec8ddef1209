"""mjdob: disturbance observers and flatness-based control tested against real physics.

After Kaldmäe & Kotta (2020), "A brief tutorial overview of disturbance observers for
nonlinear systems: application to flatness-based control".
"""
__version__ = "0.1.0"

from .errors import ConfigError, PlantFailure  # noqa: E402
from .registry import (Component, register_controller, register_observer,  # noqa: E402
                       register_reference)
from .results import Result  # noqa: E402
from .scenario import Scenario, apply_overrides, from_spec, load_toml, save_toml  # noqa: E402

# the built-in kinds register themselves: observers, then every plant module (through its
# scenario module); cheap, since no heavy dependency is imported at module level
from . import observers, scenarios  # noqa: E402,F401


def run(scenario, progress=None):
    """Run a :class:`Scenario` (see :func:`mjdob.sim.run`)."""
    from .sim import run as _run
    return _run(scenario, progress)


def get_scenario(name: str) -> Scenario:
    """A named scenario from the registry (see ``mjdob list``)."""
    from .scenarios import get
    return get(name)


__all__ = ["Component", "ConfigError", "PlantFailure", "Result", "Scenario", "apply_overrides",
           "from_spec", "get_scenario", "load_toml", "register_controller",
           "register_observer", "register_reference", "run", "save_toml"]
