"""Which kernel module, if any, runs a scenario: the plant kind's module under
:mod:`mjdob.kernels` when numba is enabled and it implements every component."""
from __future__ import annotations

import importlib
import importlib.util

from .base import numba_enabled


def module_for(plant: str):
    """The kernel module of a plant kind, or None when there is none."""
    name = f"{__package__}.{plant}"
    if importlib.util.find_spec(name) is None:
        return None
    return importlib.import_module(name)


def kernel_for(parts, scenario):
    """The kernel module that implements every component of this run, or None."""
    if not numba_enabled():
        return None
    module = module_for(scenario.plant)
    if module is None or not module.supports(parts, scenario):
        return None
    return module
