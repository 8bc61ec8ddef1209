"""Named scenarios with tags, and the figures/tables built from them.

Every module of this package (one per plant family, found with :mod:`pkgutil`, so a new
plant's scenario module needs no list entry here) registers its scenarios with
:func:`~mjdob.scenarios.catalog.scenario` and its paper figures/tables with
:func:`~mjdob.scenarios.catalog.report`; ``mjdob reproduce`` runs every scenario tagged
``paper`` and then calls each report with the results it asked for.
"""
from __future__ import annotations

import importlib
import pkgutil

from .catalog import _REPORTS, _SCENARIOS  # noqa: F401  (the CLI lists _SCENARIOS)
from .catalog import Report, get, names, report, reports, scenario

__all__ = ["MODULES", "Report", "get", "names", "report", "reports", "scenario"]

#: scenario modules, one per plant family (every public module of this package)
MODULES = tuple(m.name for m in pkgutil.iter_modules(__path__)
                if not m.name.startswith("_") and m.name != "catalog")

for _m in MODULES:
    importlib.import_module(f"{__name__}.{_m}")
