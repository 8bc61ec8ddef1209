"""Does the installed ``mujoco`` work the way the compiled kernels use it?

The MuJoCo kernels (``ucat``, ``amb``) rely on three things the bindings do not promise:

* ``MjModel._address`` and ``MjData._address`` are the addresses of the C ``mjModel`` and
  ``mjData`` structs;
* the numpy arrays ``MjData.qpos``, ``qvel``, ``ctrl``, ``qfrc_applied``, ``xfrc_applied``
  are views of that struct's buffers (what compiled code writes there, ``mj_step`` reads);
* :func:`mjdob.kernels.libmujoco.mj_step_address` is the ``mj_step`` of the very library the
  bindings loaded (another copy would step a struct it does not know); it calls
  :func:`check` before it hands out an address.

:func:`check` tests all three on a one-body model, once per process (about a
millisecond): it steps one copy through the bindings and a twin by calling the C address
with the two struct addresses, and the two must agree bit for bit. A mujoco release that
breaks any of them is refused with one line naming the version and what broke, rather
than stepping garbage; pyproject's upper bound names the releases tested.
"""
from __future__ import annotations

import ctypes

import numpy as np

from .jitcache import KernelUnavailable

#: a free body with a hinge and an actuator: qpos, qvel, ctrl and both applied forces act
_MODEL = """<mujoco><option timestep="0.01"/><worldbody>
<body name="b"><joint name="j" type="hinge" axis="0 0 1"/><joint type="slide" axis="1 0 0"/>
<geom type="box" size="0.1 0.2 0.3" mass="1"/></body></worldbody>
<actuator><motor joint="j" gear="1"/></actuator></mujoco>"""

_CHECKED: str | None = None


class BindingsError(KernelUnavailable):
    """The installed mujoco is not laid out as the kernels expect (a run with
    ``engine="auto"`` then takes the numpy loop, saying so once)."""


def _prepare(mujoco, m):
    d = mujoco.MjData(m)
    d.qpos[:] = (0.3, -0.2)
    d.qvel[:] = (1.5, 0.7)
    d.ctrl[:] = 0.4
    d.qfrc_applied[:] = (0.1, -0.3)
    d.xfrc_applied[1] = (0.5, -1.0, 2.0, 0.02, -0.01, 0.03)
    return d


def check(address: int | None = None) -> None:
    """Raise :class:`BindingsError` when the kernels cannot drive this mujoco through the
    ``mj_step`` at ``address`` (by default :func:`~.libmujoco.mj_step_address`; see the
    module); the result is remembered for the process."""
    global _CHECKED
    if _CHECKED == "ok":
        return
    if _CHECKED is not None:
        raise BindingsError(_CHECKED)
    try:
        if address is None:
            from .libmujoco import mj_step_address
            address = mj_step_address()
        _CHECKED = _why_not(address) or "ok"
    except Exception as exc:   # an attribute gone, a symbol missing, a library not found
        _CHECKED = f"{type(exc).__name__}: {exc}"
    if _CHECKED != "ok":
        import mujoco
        _CHECKED = (f"mujoco {mujoco.__version__} does not work the way mjdob's compiled "
                    f"kernels drive it ({_CHECKED}); install a release pyproject.toml "
                    "allows, or run the numpy loop (MJDOB_KERNELS=0)")
        raise BindingsError(_CHECKED)


def _why_not(address: int) -> str | None:
    """What breaks the kernels' use of the bindings with the mj_step at ``address``, or
    None."""
    import mujoco
    m = mujoco.MjModel.from_xml_string(_MODEL)
    ref, twin = _prepare(mujoco, m), _prepare(mujoco, m)
    views = {name: getattr(twin, name) for name in
             ("qpos", "qvel", "ctrl", "qfrc_applied", "xfrc_applied")}
    step = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(address)
    for _ in range(3):
        mujoco.mj_step(m, ref)
        step(m._address, twin._address)
    if not np.array_equal(ref.qpos, twin.qpos) or not np.array_equal(ref.qvel, twin.qvel):
        return ("mj_step called at its C address with MjModel._address and MjData._address "
                "does not step like mujoco.mj_step")
    for name, view in views.items():   # still the struct's buffers, not copies
        if view.ctypes.data != getattr(twin, name).ctypes.data:
            return f"MjData.{name} is a copy, not a view of the C buffer"
    twin.qvel[0] = 0.0
    step(m._address, twin._address)
    mujoco.mj_step(m, ref)
    if np.array_equal(ref.qpos, twin.qpos):
        return "writing MjData.qvel does not reach the struct that mj_step steps"
    return None
