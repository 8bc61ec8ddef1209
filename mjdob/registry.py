"""Registries of the component kinds a scenario can name: plants (with their controllers and
references) and observers. Plant modules register themselves when imported by
:mod:`mjdob.scenarios`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from .validation import check_choice


@dataclass(frozen=True)
class Component:
    """A named kind: its frozen parameter dataclass and the function that builds it."""

    params: type
    build: Callable[..., Any]
    doc: str = ""


@dataclass
class PlantKind:
    """One plant family: how to build (plant, nominal model) and what can control it.

    ``build(scenario) -> (Plant, NominalModel)``; each controller's
    ``build(params, nominal, reference, scenario) -> Controller``; each reference's
    ``build(params, scenario) -> Reference``.
    """

    name: str
    params: type
    build: Callable[..., Any]
    controllers: dict[str, Component] = field(default_factory=dict)
    references: dict[str, Component] = field(default_factory=dict)
    doc: str = ""
    #: MJCF scene for 3D views, as parts of a path under xml_models/ (None: no MJCF plant)
    scene: tuple[str, ...] | None = None
    #: ``qpos_from_result(model, x_row, extra_row) -> qpos``: pose the MJCF model from one
    #: recorded row of a Result (true state ``x`` and plant ``extra``), so a saved run can
    #: be replayed in 3D without the plant
    qpos_from_result: Callable[..., Any] | None = None


PLANTS: dict[str, PlantKind] = {}
#: observers work on any nominal model that provides what they need;
#: ``build(params, nominal, scenario) -> Observer | None``
OBSERVERS: dict[str, Component] = {}


def register_plant(kind: PlantKind) -> PlantKind:
    PLANTS[kind.name] = kind
    return kind


def register_observer(name: str, component: Component) -> None:
    OBSERVERS[name] = component


def plant_kind(name: str, field_name: str = "plant") -> PlantKind:
    _load_builtin()
    return PLANTS[check_choice(field_name, name, PLANTS)]


def _load_builtin() -> None:
    # Importing the scenarios package imports every plant module, which registers itself.
    from . import observers, scenarios  # noqa: F401
