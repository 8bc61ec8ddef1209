"""ObserverSpec: the scenario section that names the observer and its design.

It lives beside the observers (not in :mod:`mjdob.scenario`) so that the observer package
imports nothing from the scenario layer; :mod:`mjdob.scenario` re-exports it.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from ..registry import OBSERVERS
from ..validation import check_choice, check_finite

#: highest observer order k (estimates w, w', ..., w^(k-1)). The paper uses k <= 2. Each
#: order multiplies the gains by about the pole magnitude, so beyond a few derivatives the
#: estimates are peaking and rounding, not information: an order-20 BDO on the AMB gave
#: 2e19 for the 19th derivative and finished "ok". The HVAC ESO loses observability in
#: double precision from order 4 on; the AMB BDO's fourth-derivative estimate already
#: peaks 20x above the true one. A bound here refuses such designs before they run.
MAX_ORDER = 4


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
        if not 1 <= self.order <= MAX_ORDER:
            raise ConfigError(f"{where}.order: must be 1..{MAX_ORDER} (the number of estimated "
                              f"disturbance derivatives, w .. w^(k-1); beyond {MAX_ORDER} they "
                              f"are peaking and rounding), got {self.order}")
        check_finite(f"{where}.poles", self.poles)
        if self.x0 is not None:
            check_finite(f"{where}.x0", self.x0)
