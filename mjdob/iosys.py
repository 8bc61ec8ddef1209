"""The nominal model as a python-control ``NonlinearIOSystem`` (extra ``mjdob[control]``).

``x' = f(x) + g1(x) u + g2 w`` (eq. (1)) with the nominal parameters, inputs ``u`` then
``w``, states and outputs ``x``: simulate it with ``control.input_output_response``,
linearize it with ``control.linearize``, or close a loop around it in python-control.
"""
from __future__ import annotations

import numpy as np

from .errors import ConfigError
from .scenario import Scenario


def nominal_nlsys(scenario: Scenario, name: str | None = None):
    """See :func:`mjdob.nominal_nlsys`."""
    if not isinstance(scenario, Scenario):
        raise ConfigError(f"scenario: expected a mjdob.Scenario, got a "
                          f"{type(scenario).__name__}")
    try:
        import control as ct
    except ImportError as err:
        raise ConfigError("nominal_nlsys needs python-control: pip install "
                          "'mjdob[control]'") from err
    model = scenario.kind.nominal(scenario.params)   # nominal parameters only
    m = len(model.inputs)

    def updfcn(t, x, v, params):
        v = np.asarray(v, float)
        return model.dynamics(np.asarray(x, float), v[:m], v[m:])

    return ct.nlsys(updfcn, None, inputs=list(model.inputs.labels)
                    + list(model.disturbance.labels), states=list(model.state.labels),
                    outputs=list(model.state.labels), name=name or scenario.name or None,
                    dt=0)
