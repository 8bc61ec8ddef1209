"""Which kernel module, if any, runs a scenario: the plant kind's module under
:mod:`mjdob.kernels` when kernels are enabled and it implements every component.

A kernel module that exists but cannot be imported (numba missing or broken) is no
kernel: the run takes the numpy loop, and :func:`kernel_for` says so once on stderr."""
from __future__ import annotations

import importlib
import importlib.util
import os

from . import jitcache
from .base import kernels_enabled

#: kernel module name -> why it could not be imported
_BROKEN: dict[str, BaseException] = {}


def module_for(plant: str):
    """The kernel module of a plant kind (its PlantKind ``kernel`` hook), or None when it
    has none (or it cannot be imported: see :func:`kernel_for`)."""
    from ..registry import PLANTS
    kind = PLANTS.get(plant)
    name = kernel_name(kind)
    if name is None or name in _BROKEN or importlib.util.find_spec(name) is None:
        return None
    try:
        return importlib.import_module(name)
    except Exception as err:  # noqa: BLE001  (numba's ImportError, llvmlite's OSError, ...)
        _BROKEN[name] = err
        return None


def kernel_name(kind) -> str | None:
    """The kernel module of a plant kind: its own (``kernel``), else the composed loop
    where the kind declares its compiled ticks (``compiled``), else None. A kind with
    both takes the composed loop when ``MJDOB_COMPOSED`` names it (comma-separated
    plant names: the flag that compares the composed loop with a hand kernel)."""
    if kind is None:
        return None
    if kind.compiled is not None and (kind.kernel is None or kind.name in composed_plants()):
        return COMPOSED
    return kind.kernel


#: the loop composed from a plant's declared ticks (mjdob/kernels/composed.py)
COMPOSED = "mjdob.kernels.composed"
#: plant kinds with a kernel of their own that run on the composed loop instead
COMPOSED_ENV = "MJDOB_COMPOSED"


def composed_plants() -> set[str]:
    """The plant names in ``MJDOB_COMPOSED`` (read at every run: tests set it)."""
    return {n.strip() for n in os.environ.get(COMPOSED_ENV, "").split(",") if n.strip()}


def kernel_for(parts, scenario):
    """The kernel module that implements every component of this run, or None."""
    if not kernels_enabled():
        return None
    module = module_for(scenario.plant)
    from ..registry import PLANTS
    kind = PLANTS.get(scenario.plant)
    name = kernel_name(kind)
    broken = _BROKEN.get(name) if name else None
    if broken is not None:
        jitcache.unavailable(scenario.plant, broken)
    if module is None:
        return None
    reason = module.unsupported(parts, scenario)
    if reason is not None:
        jitcache.generic_loop(scenario.plant, reason, "composed" if name == COMPOSED else None)
        return None
    return module
