"""A drifting mass in a compiled loop: numbers written into a member's own MuJoCo model
copy, then what MuJoCo derives from them, as :func:`mjdob.drift.refresh_constants` does
in the generic loop (``mj_setConst`` on a scratch MjData, then ``stat.meaninertia`` as
the mean of ``dof_M0``).

A member's row of addresses (int64): the scratch MjData, ``stat.meaninertia``
(:func:`.libmujoco.meaninertia_offset`), ``dof_M0``, nv, then up to :data:`SLOTS` model
fields to write (0: unused)."""
from __future__ import annotations

import numba
import numpy as np

from . import base, libmujoco
from .jitcache import jit

_call2 = base.call2()
_as_ptr = base.as_ptr()
SCRATCH, MEANINERTIA, DOF_M0, NV, FIELD = range(5)
SLOTS = 3
WIDTH = FIELD + SLOTS


@jit
def write_and_refresh(row, values, set_const, model):
    """``values[i]`` into the model field at ``row[FIELD + i]``, then mj_setConst and
    stat.meaninertia (the module docstring)."""
    for i in range(values.shape[0]):
        if row[FIELD + i] != 0:
            numba.carray(_as_ptr(row[FIELD + i]), 1)[0] = values[i]
    _call2(set_const, model, np.uint64(row[SCRATCH]))
    nv = row[NV]
    dof_m0 = numba.carray(_as_ptr(row[DOF_M0]), nv)
    acc = 0.0
    for i in range(nv):
        acc += dof_m0[i]
    numba.carray(_as_ptr(row[MEANINERTIA]), 1)[0] = acc / nv


def available() -> bool:
    """Whether a compiled loop can refresh the constants (stat.meaninertia was found)."""
    return libmujoco.meaninertia_offset() is not None


def row_of(plant, fields: list[tuple[str, int, int]]) -> np.ndarray:
    """A member's row for its own model copy (``plant._own_model``, drift.writable_model):
    ``fields`` (model array name, row, column) name the numbers written, in order."""
    m, row = plant.model, np.zeros(WIDTH, dtype=np.int64)
    row[SCRATCH] = plant._scratch._address
    row[MEANINERTIA] = m._address + 8 * libmujoco.meaninertia_offset()
    row[DOF_M0] = m.dof_M0.ctypes.data
    row[NV] = m.nv
    for i, (name, r, c) in enumerate(fields):
        arr = getattr(m, name)
        row[FIELD + i] = arr.ctypes.data + arr.strides[0] * r + arr.strides[-1] * c \
            if arr.ndim > 1 else arr.ctypes.data + arr.strides[0] * r
    return row


def set_const_address(rows: np.ndarray) -> np.uint64:
    """mj_setConst's address when any member has a row (else 0: never called)."""
    return np.uint64(libmujoco.function_address("mj_setConst") if rows.any() else 0)
