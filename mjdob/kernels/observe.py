"""The observers' ticks for compiled loops: :mod:`mjdob.observers.bdo_tick`'s functions,
jitted (not copies), and a helper that runs one member's BDO tick."""
from __future__ import annotations

from numba.extending import register_jitable

from ..observers import bdo_tick, eso_tick
from .jitcache import jit

# bdo_predictive and bdo_current call these plain helpers: registered so that the jitted
# callers compile them (a plain function is otherwise an untyped global to numba)
register_jitable(bdo_tick._Ly)
register_jitable(bdo_tick._from_estimates)
register_jitable(bdo_tick._drift)
register_jitable(bdo_tick._finish)
bdo_start = jit(bdo_tick.bdo_start)
bdo_predictive = jit(bdo_tick.bdo_predictive)
bdo_current = jit(bdo_tick.bdo_current)
stacked = bdo_tick.stacked
register_jitable(eso_tick._mat_vec_add)
eso_step = jit(eso_tick.eso_step)


@jit
def bdo_step(O, b, T, y, f0, f1, z, w_hat, x_prev, s_n, s_rho, s_k):
    """Member b's BDO tick in its own form (``O``: the group's BDOArrays); ``f0``, ``f1``
    the nominal drift at ``x_prev`` and ``y``; ``s_*`` scratch of n, rho and (k, rho)."""
    if O.current[b]:
        bdo_current(O.L[b], O.Phi[b], O.Hm[b], O.Lc[b], O.g2p[b], T, y, f0, f1,
                    O.foh[b], z, w_hat, x_prev, s_n, s_rho, s_k)
    else:
        bdo_predictive(O.L[b], O.g2[b], T, y, f0, f1, O.foh[b], z, w_hat, x_prev, s_n,
                       s_k)
