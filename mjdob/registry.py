"""Registries of the component kinds a scenario can name: plants (with their controllers and
references) and observers.

Plant modules register themselves when imported by :mod:`mjdob.scenarios`, the built-in
observers when :mod:`mjdob.observers` is imported; ``import mjdob`` imports both, so the
registries are full before any lookup. A user's own script adds components with
:func:`register_observer`, :func:`register_controller` and :func:`register_reference`.

Builders see one side of the boundary each, never a :class:`~mjdob.scenario.Scenario`:

===========================  =====================================================
``PlantKind.plant``          ``(true_params, dt_physics) -> Plant``        (truth)
``PlantKind.nominal``        ``(params) -> NominalModel``                  (belief)
observer ``build``           ``(spec, nominal) -> Observer | None``
reference ``build``          ``(params) -> Reference``
controller ``build``         ``(params, nominal, reference) -> Controller``
===========================  =====================================================

Checks that need several sections of a scenario at once (this controller needs that
observer) go into the optional ``PlantKind.check(scenario)`` hook, which
:func:`mjdob.sim.build` calls before anything is built.

This module imports no plant, observer, controller or scenario module, not even lazily:
it is the leaf every other module registers into.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from .errors import ConfigError
from .validation import check_choice


@dataclass(frozen=True)
class Component:
    """A named kind: its frozen parameter dataclass and the function that builds it.

    For observers ``params`` is :class:`~mjdob.observers.spec.ObserverSpec` (a scenario's
    ``observer`` section has the same fields for every observer kind).
    """

    params: type
    build: Callable[..., Any]
    doc: str = ""


def no_check(scenario: Any) -> None:
    """The default :attr:`PlantKind.check`: no rule across a scenario's sections."""


@dataclass
class PlantKind:
    """One plant family: how to build its truth and its belief, and what can control it.

    See the module docstring for the builder signatures.
    """

    name: str
    params: type
    #: ``plant(true_params, dt_physics) -> Plant``: the truth, with the mismatch applied
    plant: Callable[[Any, float], Any]
    #: ``nominal(params) -> NominalModel``: the belief, from the nominal parameters only
    nominal: Callable[[Any], Any]
    controllers: dict[str, Component] = field(default_factory=dict)
    references: dict[str, Component] = field(default_factory=dict)
    doc: str = ""
    #: MJCF scene for 3D views, as parts of a path under xml_models/ (None: no MJCF plant)
    scene: tuple[str, ...] | None = None
    #: ``qpos_from_result(model, x_row, extra_row) -> qpos``: pose the MJCF model from one
    #: recorded row of a Result (true state ``x`` and plant ``extra``), so a saved run can
    #: be replayed in 3D without the plant
    qpos_from_result: Callable[..., Any] | None = None
    #: ``check(scenario)``: raise ConfigError for combinations of sections that cannot run
    #: together (called by sim.build before anything is built)
    check: Callable[[Any], None] = no_check
    #: ``view(result, model, qpos_fn, speed, fps, max_frames) -> mjdob.viz.view.View``: the
    #: plant's own 3D layers (None: the generic MJCF view). Import viz code inside the hook,
    #: so that importing the plant module does not import meshcat.
    view: Callable[..., Any] | None = None
    #: half-width of the settling band per controlled output label, in its units
    #: (:func:`mjdob.kpis.settling_band`; an output without one: a share of its error)
    settling_bands: dict[str, float] = field(default_factory=dict)
    #: ``kpis(result) -> {name: labelled value}``: the plant's own KPIs (mjdob.kpis)
    kpis: Callable[[Any], dict] | None = None
    #: the specification h* is measured against (a mjdob.sampling.SamplingSpec), or None
    sampling: Any = None
    #: the module of the plant's compiled loop (``unsupported``, ``group_key``, ``Group``;
    #: mjdob/kernels/base.py), or None: its runs take the generic loop
    kernel: str | None = None
    #: the plant's tick functions for the composed compiled loop (a
    #: mjdob.plants.compiled.CompiledPlant: truth step over a true-parameter record, belief
    #: maps over a nominal record), or None. With it and no ``kernel``, runs take
    #: mjdob.kernels.composed: a fourth plant gets compiled runs without a kernel of its own
    compiled: Any = None


PLANTS: dict[str, PlantKind] = {}
#: observers work on any nominal model that provides what they need
OBSERVERS: dict[str, Component] = {}


def register_plant(kind: PlantKind) -> PlantKind:
    """Add (or replace) a plant kind under ``kind.name``."""
    PLANTS[kind.name] = kind
    return kind


def register_observer(name: str, component: Component, replace: bool = False) -> None:
    """Make ``observer.type = name`` build ``component.build(spec, nominal)``.

    ``replace=True`` allows replacing an observer already registered under ``name``.
    """
    _add(OBSERVERS, "observer", name, component, replace)


def register_controller(plant: str, name: str, component: Component,
                        replace: bool = False) -> None:
    """Make ``controller.type = name`` of plant kind ``plant`` build
    ``component.build(params, nominal, reference)``; ``params`` is an instance of
    ``component.params``, a frozen dataclass used by no other controller of the plant."""
    _add(plant_kind(plant).controllers, f"{plant} controller", name, component, replace)


def register_reference(plant: str, name: str, component: Component,
                       replace: bool = False) -> None:
    """Make ``reference.type = name`` of plant kind ``plant`` build ``component.build(params)``."""
    _add(plant_kind(plant).references, f"{plant} reference", name, component, replace)


def _add(table: dict[str, Component], what: str, name: str, component: Component,
         replace: bool) -> None:
    if not isinstance(component, Component):
        raise ConfigError(f"{what} {name!r}: expected a mjdob.Component, got "
                          f"{type(component).__name__}")
    if name in table and not replace:
        raise ConfigError(f"{what} {name!r} is already registered; pass replace=True to "
                          "replace it")
    # scenarios find a section's name from its parameter type, so types must be unique
    # (observers all share ObserverSpec and are named by observer.type instead)
    if what != "observer":
        clash = [k for k, c in table.items() if c.params is component.params and k != name]
        if clash:
            raise ConfigError(f"{what} {name!r}: parameter type {component.params.__name__} "
                              f"is already used by {clash[0]!r}; give it its own dataclass")
    table[name] = component


def plant_kind(name: str, field_name: str = "plant") -> PlantKind:
    """The registered plant kind ``name``; a ConfigError naming the known ones otherwise."""
    return PLANTS[check_choice(field_name, name, PLANTS)]
