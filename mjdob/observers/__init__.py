"""Disturbance observers: the generalized BDO (eq. (4)) and the ESO (eqs. (22)-(23)),
registered under the names a scenario's ``observer.type`` takes."""
from ..registry import Component, register_observer
from ..scenario import ObserverSpec
from .base import Estimate, Observer
from .bdo import BDO, build_bdo
from .eso import ESO, ExtendedSystem, build_eso

register_observer("none", Component(ObserverSpec, lambda spec, nominal, sc: None,
                                    "no observer: the controller gets w_hat = 0"))
register_observer("eso", Component(ObserverSpec, build_eso, "extended state observer (23)"))
register_observer("bdo", Component(ObserverSpec, build_bdo, "generalized BDO (4)"))

__all__ = ["BDO", "ESO", "Estimate", "ExtendedSystem", "Observer"]
