"""The libmujoco that the ``mujoco`` bindings loaded, opened with ctypes: the address of
its ``mj_step`` (which the kernels call from compiled code) and its C globals (MuJoCo's
stage timer, :func:`.base.timer_off`). Found once per process."""
from __future__ import annotations

import ctypes
import glob
import os
import sys

from ..errors import one_line

_MJ_STEP = None
_LIB = None   # the loaded libmujoco (ctypes), found with mj_step


def _library_names(version: str) -> tuple[list[str], list[str]]:
    """File names of libmujoco on this platform: the installed version's exact name as
    the wheels ship it, then patterns for any other layout."""
    if sys.platform == "win32":
        return ["mujoco.dll"], ["mujoco*.dll"]
    if sys.platform == "darwin":
        return [f"libmujoco.{version}.dylib", "libmujoco.dylib"], ["libmujoco*.dylib"]
    return [f"libmujoco.so.{version}", "libmujoco.so"], ["libmujoco.so*"]


def mj_step_address() -> int:
    """Address of ``mj_step`` in the libmujoco that the ``mujoco`` bindings loaded.

    ``import mujoco`` has loaded the library already; the bindings' extension modules link
    it from their own folder (their rpath / loader path; mujoco >= 4 ships it in the
    ``mujoco-core`` wheel, which installs into the same ``mujoco`` package folder). Opening
    that file again gives the loaded library, not a second copy. Tried in turn: the
    process's global symbols (a library loaded RTLD_GLOBAL or linked in), then the exact
    file name of the installed version and a pattern, in the extension's folder and every
    folder of the ``mujoco`` package; a file whose ``mj_versionString`` is not the
    bindings' version is skipped (a call into another version's mj_step would crash).
    Raises :class:`~.jitcache.KernelUnavailable` naming what was tried."""
    global _MJ_STEP, _LIB
    if _MJ_STEP is None:
        lib, address = _find_mj_step()
        _MJ_STEP, _LIB = address, lib
    return _MJ_STEP


def library():
    """The loaded libmujoco (ctypes), found with ``mj_step``."""
    mj_step_address()
    return _LIB


def _find_mj_step() -> tuple:
    import mujoco

    from .jitcache import KernelUnavailable
    version = mujoco.mj_versionString()
    try:
        lib = ctypes.CDLL(None)
        return lib, _address(lib, version)
    except (OSError, TypeError, AttributeError):   # not global (or Windows: no CDLL(None))
        pass
    extension = getattr(getattr(mujoco, "_functions", None), "__file__", mujoco.__file__)
    folders = [os.path.dirname(extension), *getattr(mujoco, "__path__", ())]
    folders = list(dict.fromkeys(os.path.abspath(f) for f in folders))
    exact, patterns = _library_names(version)
    tried = []
    for folder in folders:
        paths = [os.path.join(folder, n) for n in exact]
        for pattern in patterns:
            paths += sorted(glob.glob(os.path.join(folder, pattern)))
        for path in dict.fromkeys(paths):
            if not os.path.isfile(path):
                continue
            try:
                lib = ctypes.CDLL(path)
                return lib, _address(lib, version)
            except (OSError, AttributeError) as err:
                tried.append(f"{path} ({one_line(str(err))})")
    looked = ", ".join(tried) if tried else (f"{' / '.join(exact + patterns)} in "
                                              f"{', '.join(folders)}")
    raise KernelUnavailable(f"MuJoCo {version}'s library (mj_step) not found: tried the "
                            f"process's symbols and {looked}")


def _address(lib, version: str) -> int:
    """``mj_step``'s address in ``lib`` if it is MuJoCo ``version`` (else AttributeError)."""
    lib.mj_versionString.restype = ctypes.c_char_p
    found = lib.mj_versionString().decode()
    if found != version:
        raise AttributeError(f"MuJoCo {found}")
    return ctypes.cast(lib.mj_step, ctypes.c_void_p).value


def function_address(name: str) -> int:
    """Address of the C function ``name`` (e.g. ``mj_setConst``) in the same library."""
    return ctypes.cast(getattr(library(), name), ctypes.c_void_p).value


_MEANINERTIA = "unknown"


def meaninertia_offset() -> int | None:
    """Where ``mjModel.stat.meaninertia`` sits in the C struct, in doubles from its start
    (None: not found). The bindings give no address for it; a drifting mass needs it,
    since ``mj_setConst`` leaves it as it was (:func:`mjdob.drift.refresh_constants`). It
    is found once, on a small model, as the one double that follows two different values
    written through the bindings; the struct holds some 2,000 fields, all of them before
    its arrays, so the 1,024 doubles read are inside it."""
    global _MEANINERTIA
    if _MEANINERTIA == "unknown":
        import mujoco
        m = mujoco.MjModel.from_xml_string(
            "<mujoco><worldbody><body><joint type='slide'/><geom size='.1'/></body>"
            "</worldbody></mujoco>")
        found = None
        for value in (1.234567891e-77, -9.87654321e-66):
            m.stat.meaninertia = value
            words = (ctypes.c_double * 1024).from_address(m._address)
            hits = {i for i in range(1024) if words[i] == value}
            found = hits if found is None else found & hits
        _MEANINERTIA = found.pop() if found and len(found) == 1 else None
    return _MEANINERTIA
