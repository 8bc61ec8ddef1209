"""The installed mujoco works the way the compiled kernels drive it (mjdob.kernels.bindings),
and a release that does not is refused with one line, not stepped."""
import ctypes

import numpy as np
import pytest

import mujoco
import mjdob
from mjdob.kernels import base, bindings, libmujoco


@pytest.fixture(autouse=True)
def fresh_check(monkeypatch):
    monkeypatch.setattr(bindings, "_CHECKED", None)


def _address_of(name: str) -> int:
    """The address of another C function of the library mj_step came from."""
    step = base.mj_step_address()
    for handle in (ctypes.CDLL(p) for p in _loaded_libmujoco()):
        if ctypes.cast(handle.mj_step, ctypes.c_void_p).value == step:
            return ctypes.cast(getattr(handle, name), ctypes.c_void_p).value
    pytest.skip("the library mj_step came from is not open by file name here")


def _loaded_libmujoco():
    import os
    if not os.path.exists("/proc/self/maps"):
        pytest.skip("no /proc/self/maps to find the loaded library by")
    with open("/proc/self/maps") as f:
        return sorted({line.split()[-1] for line in f if "libmujoco" in line})


def test_the_installed_mujoco_passes():
    bindings.check()
    bindings.check()     # remembered


def test_a_wrong_mj_step_is_refused_with_one_line(monkeypatch):
    # mj_forward computes accelerations but does not integrate: the twin does not move
    forward = _address_of("mj_forward")
    monkeypatch.setattr(bindings, "_CHECKED", None)   # (finding it checked the real one)
    monkeypatch.setattr(libmujoco, "mj_step_address", lambda: forward)
    with pytest.raises(bindings.BindingsError) as err:
        bindings.check()
    msg = str(err.value)
    assert msg == (f"mujoco {mujoco.__version__} does not work the way mjdob's compiled "
                   "kernels drive it (mj_step called at its C address with MjModel._address "
                   "and MjData._address does not step like mujoco.mj_step); install a release "
                   "pyproject.toml allows, or run the numpy loop (MJDOB_KERNELS=0)")
    with pytest.raises(bindings.BindingsError, match="does not step like"):
        bindings.check()     # the verdict is kept for the process


def test_a_missing_private_attribute_is_refused_with_one_line(monkeypatch):
    monkeypatch.setattr(mujoco.MjData, "_address", property(
        lambda self: (_ for _ in ()).throw(AttributeError("no _address"))), raising=False)
    with pytest.raises(bindings.BindingsError, match=r"\(AttributeError: no _address\)"):
        bindings.check()


def test_a_run_on_a_mujoco_the_kernels_cannot_drive_takes_the_numpy_loop(monkeypatch, capsys):
    """engine='auto' on broken bindings: the numpy loop's numbers, engine 'numpy' in the
    result, and one line on stderr saying why."""
    from mjdob.kernels import jitcache
    forward = _address_of("mj_forward")
    lib = libmujoco.library()
    monkeypatch.setattr(bindings, "_CHECKED", None)   # (finding it checked the real one)
    monkeypatch.setattr(libmujoco, "_MJ_STEP", None)
    monkeypatch.setattr(libmujoco, "_find_mj_step", lambda: (lib, forward))
    monkeypatch.setattr(jitcache, "_TOLD", set())
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["horizon=0.2"])
    res = mjdob.run(sc)
    err = capsys.readouterr().err
    assert res.ok and res.engine == "numpy"
    assert np.array_equal(res.x, mjdob.run(sc, engine="numpy").x)
    lines = [ln for ln in err.splitlines() if ln.startswith("mjdob: compiled kernels")]
    assert len(lines) == 1 and "does not step like mujoco.mj_step" in lines[0], err
    with pytest.raises(bindings.BindingsError):   # no address handed out for a failed check
        base.mj_step_address()
