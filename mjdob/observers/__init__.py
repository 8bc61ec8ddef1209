"""Disturbance observers: the generalized BDO (eq. (4)) and the ESO (eqs. (22)-(23)),
registered under the names a scenario's ``observer.type`` takes.

Every observer kind is built as ``build(spec, nominal) -> Observer | None`` from its
:class:`~mjdob.observers.spec.ObserverSpec` and the nominal model alone.
"""
from ..registry import Component, register_observer
from .base import Estimate, Observer
from .bdo import BDO, build_bdo
from .eso import ESO, ExtendedSystem, build_eso
from .spec import ObserverSpec


def _no_observer(spec, nominal):
    return None


register_observer("none", Component(ObserverSpec, _no_observer,
                                    "no observer: the controller gets w_hat = 0"))
register_observer("eso", Component(ObserverSpec, build_eso, "extended state observer (23)"))
register_observer("bdo", Component(ObserverSpec, build_bdo, "generalized BDO (4)"))

__all__ = ["BDO", "ESO", "Estimate", "ExtendedSystem", "Observer", "ObserverSpec"]
