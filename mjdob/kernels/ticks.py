"""Shared tick functions of components other than observers, jitted (not copies) for the
kernels: the pose references' rows (:mod:`mjdob.reference_tick`) and observer
conditioning (:mod:`mjdob.controllers.conditioning_tick`)."""
from __future__ import annotations

from numba.extending import register_jitable

from .. import reference_tick
from ..controllers import conditioning_tick
from .jitcache import jit

# plain helpers the jitted ticks call: registered so that their callers compile them
register_jitable(reference_tick.horner)
register_jitable(reference_tick._circle_xy)
register_jitable(conditioning_tick._clip)
pose_rows = jit(reference_tick.pose_rows)
condition_command = jit(conditioning_tick.condition_command)
