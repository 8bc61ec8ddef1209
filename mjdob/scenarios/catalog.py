"""The catalogue of named scenarios and paper reports that scenario modules fill.

Kept apart from the package ``__init__`` (which discovers and imports the scenario
modules) so that a scenario module imports this catalogue, not the package that imports
it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..errors import ConfigError
from ..scenario import Scenario, from_spec


@dataclass(frozen=True)
class Report:
    """A figure or table made from the results of some named scenarios.

    ``make(results, out_dir) -> list of written paths``; ``results`` maps scenario name to
    :class:`~mjdob.results.Result`.
    """

    name: str
    scenarios: tuple[str, ...]
    make: Callable[..., list[Path]]


_SCENARIOS: dict[str, Callable[[], dict]] = {}
_REPORTS: dict[str, Report] = {}


def scenario(name: str) -> Callable:
    """Decorator registering a function that returns a scenario spec (a plain dict)."""
    def wrap(fn: Callable[[], dict]) -> Callable[[], dict]:
        if name in _SCENARIOS:
            raise ValueError(f"scenario {name!r} registered twice")
        _SCENARIOS[name] = fn
        return fn
    return wrap


def report(name: str, *scenario_names: str) -> Callable:
    """Decorator registering a paper figure/table built from the named scenarios."""
    def wrap(fn):
        _REPORTS[name] = Report(name, tuple(scenario_names), fn)
        return fn
    return wrap


def get(name: str) -> Scenario:
    """The named scenario, validated; clear error listing the names for an unknown one."""
    if name not in _SCENARIOS:
        raise ConfigError(f"scenario: unknown name {name!r}; known: {', '.join(names())}")
    spec = dict(_SCENARIOS[name]())
    spec.setdefault("name", name)
    return from_spec(spec)


def names(tag: str | None = None) -> list[str]:
    """Registered scenario names (those carrying ``tag`` if given), sorted."""
    if tag is None:
        return sorted(_SCENARIOS)
    return sorted(n for n in _SCENARIOS if tag in _SCENARIOS[n]().get("tags", ()))


def reports() -> list[Report]:
    return [_REPORTS[k] for k in sorted(_REPORTS)]
