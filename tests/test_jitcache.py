"""Kernels that never break a run (mjdob.kernels.jitcache): where numba caches, the numpy
loop where a kernel cannot be imported or compiled (one line on stderr, engine recorded),
the compile notice, and finding MuJoCo's library as the bindings loaded it."""
import json
import time
import types

import numpy as np
import pytest

import mjdob
from mjdob import Result
from mjdob.kernels import base, jitcache, libmujoco, select

numba = pytest.importorskip("numba")


@pytest.fixture
def choice(monkeypatch):
    """A fresh cache choice; ``choice(in_tree, user)`` says which folders are writable."""
    def make(in_tree: bool, user: bool):
        monkeypatch.setattr(jitcache, "_CHOICE", None)
        monkeypatch.setattr(jitcache, "_writable", lambda folder: (
            user if "mjdob" in folder.parts[-2:] else in_tree))
        return jitcache.cache_choice()
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    return make


def test_the_cache_goes_in_tree_then_to_the_user_folder_then_nowhere(choice, monkeypatch,
                                                                     tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert choice(in_tree=True, user=True) == (True, None)
    assert choice(in_tree=False, user=True) == (True, str(tmp_path / "mjdob" / "numba"))
    assert choice(in_tree=False, user=False) == (False, None)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "theirs"))   # the user's choice
    monkeypatch.setattr(jitcache, "_CHOICE", None)
    assert jitcache.cache_choice() == (True, None)


def test_no_home_no_xdg_is_no_user_folder(monkeypatch):
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", "/nonexistent-home")
    assert str(jitcache.user_cache_dir()) == "/nonexistent-home/.cache/mjdob/numba"
    monkeypatch.setenv("XDG_CACHE_HOME", "")
    assert str(jitcache.user_cache_dir()).startswith("/nonexistent-home/")


def _add(lo, hi):
    return lo + hi


def test_jit_caches_in_the_chosen_folder_for_mjdob_only(monkeypatch, tmp_path):
    monkeypatch.setattr(jitcache, "_CHOICE", (True, str(tmp_path)))
    before = numba.config.CACHE_DIR
    fn = jitcache.jit(_add)
    assert fn(1, 2) == 3
    assert fn._cache.cache_path.startswith(str(tmp_path))
    assert any(tmp_path.rglob("*.nbi"))
    assert numba.config.CACHE_DIR == before   # other numba code keeps its own cache


def test_jit_compiles_in_memory_where_no_folder_is_writable(monkeypatch):
    monkeypatch.setattr(jitcache, "_CHOICE", (False, None))
    fn = jitcache.jit(_add)
    assert fn(2, 3) == 5 and fn._cache.__class__.__name__ == "NullCache"
    # a function numba cannot place (its source file is gone): the same, not "no locator"
    monkeypatch.setattr(jitcache, "_CHOICE", (True, None))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    code = _add.__code__.replace(co_filename="/nonexistent/made.py")
    assert jitcache.jit(types.FunctionType(code, globals(), "made"))(2, 3) == 5


class _Slow:
    """A stand-in for a dispatcher whose compile takes ``seconds`` (or raises)."""

    def __init__(self, seconds=0.0, error=None):
        self.overloads, self.seconds, self.error = {}, seconds, error

    def compile(self, sig):
        time.sleep(self.seconds)
        if self.error:
            raise self.error
        self.overloads[sig] = True


def test_the_compile_notice_is_one_line_and_only_for_a_long_first_dispatch(capsys,
                                                                          monkeypatch):
    monkeypatch.setattr(jitcache, "NOTICE_AFTER", 0.05)
    monkeypatch.setattr(jitcache, "_CHOICE", (True, None))
    monkeypatch.setattr(jitcache, "compile_notices", True)
    fn = _Slow(0.3)
    jitcache.compiled(fn, (0, 1.0), "ucat")
    assert capsys.readouterr().err == ("mjdob: compiling the U-CAT kernel once (about 15 s); "
                                       "later runs load it from the cache\n")
    jitcache.compiled(fn, (0, 1.0), "ucat")        # compiled already: nothing
    jitcache.compiled(_Slow(0.0), (0, 1.0), "ucat")  # a quick cache load: nothing
    monkeypatch.setattr(jitcache, "compile_notices", False)   # --quiet
    jitcache.compiled(_Slow(0.3), (0, 1.0), "ucat")
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(jitcache, "compile_notices", True)
    monkeypatch.setattr(jitcache, "_CHOICE", (False, None))
    jitcache.compiled(_Slow(0.3), (0, 1.0), "hvac")
    assert "every run compiles" in capsys.readouterr().err


def test_quiet_silences_the_compile_notice_for_that_call_only(capsys, monkeypatch):
    from mjdob import cli
    monkeypatch.setattr(jitcache, "compile_notices", True)
    seen = []
    monkeypatch.setattr(cli, "cmd_run", lambda args: seen.append(jitcache.compile_notices))
    cli.main(["run", "hvac-paper", "--quiet"])
    cli.main(["run", "hvac-paper"])
    assert seen == [False, True] and jitcache.compile_notices   # as before, after the call


def test_a_compiler_failure_is_kernel_unavailable_in_one_line():
    err = numba.core.errors.TypingError("Failed in nopython mode pipeline\n\nmore\nlines")
    with pytest.raises(jitcache.KernelUnavailable) as caught:
        jitcache.compiled(_Slow(0.0, err), (0,), "amb")
    assert str(caught.value) == ("compiling the AMB kernel failed: TypingError: Failed in "
                                 "nopython mode pipeline")


def _short(name, horizon):
    return mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}"])


@pytest.fixture
def told(monkeypatch):
    monkeypatch.setattr(jitcache, "_TOLD", set())


def test_auto_runs_the_numpy_loop_where_compiling_fails(capsys, monkeypatch, told,
                                                        tmp_path):
    sc = _short("ucat-paper", 0.05)
    want = mjdob.run(sc, engine="numpy")
    kernel = mjdob.run(sc)
    assert kernel.engine == "kernel" and want.engine == "numpy"

    def broken(fn, args, kernel):
        raise jitcache.KernelUnavailable("compiling the U-CAT kernel failed: LLVM says no")
    monkeypatch.setattr(jitcache, "compiled", broken)
    capsys.readouterr()
    res = mjdob.run(sc)
    assert res.engine == "numpy"
    for k, v in want.arrays.items():   # fresh noise and disturbance streams: the same run
        assert np.array_equal(res.arrays[k], v, equal_nan=True), k
    assert capsys.readouterr().err == (
        "mjdob: compiled kernels unavailable (compiling the U-CAT kernel failed: LLVM says "
        "no); running the numpy loop, about 30x slower for U-CAT\n")
    batch = mjdob.run_batch([sc, sc])   # the batch engine too, and said only once
    assert [r.engine for r in batch] == ["numpy", "numpy"]
    assert np.array_equal(batch[1].x, want.x) and capsys.readouterr().err == ""
    res.save(tmp_path / "r")
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["engine"] == "numpy"
    assert Result.load(tmp_path / "r").engine == "numpy"


def test_a_kernel_module_that_cannot_be_imported_is_the_numpy_loop(capsys, monkeypatch,
                                                                   told):
    monkeypatch.setitem(select._BROKEN, "mjdob.kernels.hvac",
                        ImportError("Numba needs NumPy 2.3 or less\nGot NumPy 2.4."))
    res = mjdob.run(_short("hvac-paper", 60))
    assert res.ok and res.engine == "numpy"
    assert capsys.readouterr().err == (
        "mjdob: compiled kernels unavailable (ImportError: Numba needs NumPy 2.3 or less); "
        "running the numpy loop, about 700x slower for HVAC\n")
    monkeypatch.setenv("MJDOB_KERNELS", "0")   # the user's choice: not a word
    monkeypatch.setattr(jitcache, "_TOLD", set())
    assert mjdob.run(_short("hvac-paper", 60)).engine == "numpy"
    assert capsys.readouterr().err == ""


def test_a_folder_saved_before_the_engine_was_recorded_loads(tmp_path):
    mjdob.run(_short("hvac-paper", 60)).save(tmp_path)
    path = tmp_path / "summary.json"
    summary = json.loads(path.read_text())
    assert summary["engine"] == "kernel"
    del summary["engine"]
    path.write_text(json.dumps(summary))
    assert Result.load(tmp_path).engine == ""
    summary["engine"] = 3
    path.write_text(json.dumps(summary))
    with pytest.raises(mjdob.ResultError, match="engine must be text"):
        Result.load(tmp_path)


def test_mj_step_is_the_loaded_library_s_and_a_missing_one_is_named(monkeypatch):
    import ctypes
    import glob
    import os

    import mujoco
    address = base.mj_step_address()
    folder = os.path.dirname(mujoco._functions.__file__)   # where the bindings link it from
    lib = ctypes.CDLL(next(path for pattern in ("libmujoco.so*", "libmujoco.*dylib",
                                                "mujoco.dll")
                           for path in glob.glob(os.path.join(folder, pattern))))
    assert address == ctypes.cast(lib.mj_step, ctypes.c_void_p).value
    monkeypatch.setattr(libmujoco, "_MJ_STEP", None)
    monkeypatch.setattr(libmujoco, "_library_names", lambda v: (["libnothing.so.9"], ["libno*"]))
    monkeypatch.setattr(ctypes, "CDLL", _NoGlobals(ctypes.CDLL))
    with pytest.raises(jitcache.KernelUnavailable) as caught:
        base.mj_step_address()
    text = str(caught.value)
    assert text.startswith(f"MuJoCo {mujoco.mj_versionString()}'s library (mj_step) not "
                           "found: tried the process's symbols and libnothing.so.9 / libno*")
    assert "\n" not in text


class _NoGlobals:
    """ctypes.CDLL, except that the process's own symbols have no mj_step."""

    def __init__(self, cdll):
        self.cdll = cdll

    def __call__(self, name, *a, **k):
        if name is None:
            raise OSError("no global mj_step here")
        return self.cdll(name, *a, **k)


def test_compiled_remembers_kinds_and_compiles_for_new_ones():
    """``compiled`` skips typing for argument kinds it has seen (cheap), and still
    compiles for a new dtype, rank, layout or writeability."""
    import numba
    fn = numba.njit(lambda a: a.sum())
    c = np.zeros(4)
    jitcache.compiled(fn, (c,), "filters")
    assert len(fn.overloads) == 1
    jitcache.compiled(fn, (np.ones(4),), "filters")            # the same kinds: nothing
    assert len(fn.overloads) == 1
    readonly = np.zeros(4)
    readonly.flags.writeable = False
    for other in (np.zeros(4, np.float32), np.zeros((2, 2)), np.zeros(8)[::2], readonly):
        before = len(fn.overloads)
        jitcache.compiled(fn, (other,), "filters")
        assert len(fn.overloads) == before + 1, other


def test_a_cached_kernel_is_recompiled_when_a_dependency_changes(monkeypatch, tmp_path):
    """numba alone keys a cached function on its own file: a kernel calling a tick
    function of mjdob/sensors.py kept the old compiled call after an edit of that file.
    The dependency stamp (every file of jitcache.DEPENDENCIES) is in the cache's key."""
    monkeypatch.setattr(jitcache, "_CHOICE", (True, str(tmp_path)))
    stamp = jitcache.dependency_stamp()
    assert any(name == "sensors.py" for name, *_ in stamp)
    assert any(name == "kernels/ucat.py" for name, *_ in stamp)
    first = jitcache.jit(_add)
    assert first(1, 2) == 3 and first.stats.cache_misses   # compiled and saved
    again = jitcache.jit(_add)
    assert again(1, 2) == 3 and again.stats.cache_hits    # loaded: nothing changed
    edited = stamp[:-1] + ((stamp[-1][0], stamp[-1][1] + 1.0, stamp[-1][2]),)
    monkeypatch.setattr(jitcache, "dependency_stamp", lambda: edited)
    after = jitcache.jit(_add)
    assert after(1, 2) == 3 and not after.stats.cache_hits and after.stats.cache_misses


def test_an_index_naming_a_renamed_module_is_dropped(tmp_path, monkeypatch):
    """numba unpickles a cache index before it compares stamps: an index whose signatures
    name a module that no longer exists (a record type's, after a rename) is removed so
    the kernel compiles fresh; a readable index beside it stays."""
    import pickle
    import sys
    import types
    from types import SimpleNamespace

    from mjdob.kernels import jitcache
    mod = types.ModuleType("mjdob_renamed_since")
    Rec = type("Rec", (), {"__module__": mod.__name__})
    mod.Rec = Rec
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    stale = pickle.dumps(("stamp", {(Rec,): "f.nbc"}))
    fresh = pickle.dumps(("stamp", {(1.0,): "g.nbc"}))
    monkeypatch.delitem(sys.modules, mod.__name__)
    for name, data in (("stale.nbi", stale), ("fresh.nbi", fresh)):
        (tmp_path / name).write_bytes(pickle.dumps("0.60") + data)
    cache_file = SimpleNamespace(_index_path=str(tmp_path / "kernel.nbi"))
    dispatcher = SimpleNamespace(_cache=SimpleNamespace(_cache_file=cache_file))
    assert jitcache._drop_stale_index(dispatcher) is True
    assert not (tmp_path / "stale.nbi").exists() and (tmp_path / "fresh.nbi").exists()
    assert jitcache._drop_stale_index(dispatcher) is False   # nothing left to drop
