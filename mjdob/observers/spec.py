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


#: discrete-time forms and holds (which hold goes with which form: ESO.FORMS, BDO.FORMS)
FORMS = ("predictive", "current")
HOLDS = ("midpoint", "zoh", "foh")


@dataclass(frozen=True)
class ObserverSpec:
    """Which disturbance observer runs and its design.

    type: a registered observer name: ``none``, ``bdo`` (generalized basic observer, eq.
    (4)), ``eso`` (eqs. (22)-(23)) or one added with :func:`mjdob.register_observer`.
    poles: desired error poles in 1/s (BDO: ``order`` of them, the same for every
    disturbance channel; ESO: one per extended state). order: BDO order k (k = 1 is eq. (2)).
    x0: initial observer state (ESO: the extended state; BDO: the estimates w, w', ...);
    zeros when omitted.
    form: the discrete-time form (``docs/SAMPLING.md``): ``predictive`` (the default, the
    continuous design stepped exactly over each period) or ``current`` (the current
    estimator designed in discrete time: it uses the sample just taken). Observers added
    with :func:`mjdob.register_observer` may ignore it.
    poles_z: z-plane poles of the ``current`` form (inside the unit circle); when empty,
    the continuous ``poles`` are mapped by ``z = exp(s dt_control)``.
    hold: how y (ESO) or the state in the nominal drift (BDO) is held between samples:
    ESO ``midpoint`` (predictive default), ``zoh`` (current default), ``foh``; BDO ``foh``
    (trapezoid, the default) or ``zoh``. Empty: the form's default.
    lumped: extra lumped-error channels the BDO estimates besides the model's disturbance,
    by a name the nominal model offers (``nominal.lumped(name)``): AMB ``flux``, the
    errors of the flux equations (24) (docs/FLUX_OBSERVER.md). Empty (the default): none.
    lumped_poles: error poles of the lumped channels (``order`` of them, the same design
    per channel); empty: ``poles``.
    """

    type: str = "none"
    poles: tuple[float, ...] = ()
    order: int = 1
    x0: tuple[float, ...] | None = None
    form: str = "predictive"
    poles_z: tuple[float, ...] = ()
    hold: str = ""
    lumped: str = ""
    lumped_poles: tuple[float, ...] = ()

    def validate(self, where):
        check_choice(f"{where}.type", self.type, OBSERVERS)
        check_choice(f"{where}.form", self.form, FORMS)
        if self.hold:
            check_choice(f"{where}.hold", self.hold, HOLDS)
        if not 1 <= self.order <= MAX_ORDER:
            raise ConfigError(f"{where}.order: must be 1..{MAX_ORDER} (the number of estimated "
                              f"disturbance derivatives, w .. w^(k-1); beyond {MAX_ORDER} they "
                              f"are peaking and rounding), got {self.order}")
        check_finite(f"{where}.poles", self.poles)
        if self.lumped and self.type != "bdo":
            raise ConfigError(f"{where}.lumped: only the 'bdo' observer estimates lumped "
                              f"channels, got type {self.type!r} with lumped {self.lumped!r}")
        check_finite(f"{where}.lumped_poles", self.lumped_poles)
        if self.x0 is not None:
            check_finite(f"{where}.x0", self.x0)
