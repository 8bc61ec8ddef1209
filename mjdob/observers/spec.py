"""ObserverSpec: the scenario section that names the observer and its design.

It lives beside the observers (not in :mod:`mjdob.scenario`) so that the observer package
imports nothing from the scenario layer; :mod:`mjdob.scenario` re-exports it.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from ..registry import OBSERVERS
from ..validation import check_choice


@dataclass(frozen=True)
class ObserverSpec:
    """Which disturbance observer runs and its design.

    type: a registered observer name: ``none``, ``bdo`` (generalized basic observer, eq.
    (4)), ``eso`` (eqs. (22)-(23)) or one added with :func:`mjdob.register_observer`.
    poles: desired error poles in 1/s (BDO: ``order`` of them, the same for every
    disturbance channel; ESO: one per extended state). order: BDO order k (k = 1 is eq. (2)).
    x0: initial observer state (ESO: the extended state; BDO: the estimates w, w', ...);
    zeros when omitted.
    """

    type: str = "none"
    poles: tuple[float, ...] = ()
    order: int = 1
    x0: tuple[float, ...] | None = None

    def validate(self, where):
        check_choice(f"{where}.type", self.type, OBSERVERS)
        if self.order < 1:
            raise ConfigError(f"{where}.order: must be >= 1, got {self.order}")
