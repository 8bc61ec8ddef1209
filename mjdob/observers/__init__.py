"""Disturbance observers: the generalized BDO (eq. (4)) and the ESO (eqs. (22)-(23))."""
from .base import Estimate, Observer
from .bdo import BDO
from .eso import ESO, ExtendedSystem, _register

_register()

__all__ = ["BDO", "ESO", "Estimate", "ExtendedSystem", "Observer"]
