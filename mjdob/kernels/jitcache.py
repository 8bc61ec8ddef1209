"""How every kernel function is compiled: one cache choice, and failures that end in the
numpy loop instead of a crashed run.

numba fixes the cache folder of an ``@njit(cache=True)`` function when the function is
*decorated* (the kernel module is imported): NUMBA_CACHE_DIR, else ``__pycache__`` next to
the source, else numba's user-wide folder; with none writable the decoration raises
("cannot cache function 'body_accel': no locator available"), which ended every run of
an install in a read-only site-packages by a user without a writable HOME. So the kernel
modules decorate with :func:`jit`, which makes one choice for all of them:

1. NUMBA_CACHE_DIR set by the user: numba uses it, as they asked;
2. the package's ``mjdob/kernels/__pycache__`` writable: numba's in-tree cache;
3. else mjdob's user cache folder, ``$XDG_CACHE_HOME/mjdob/numba`` (``~/.cache/mjdob/numba``;
   ``%LOCALAPPDATA%\\mjdob\\numba`` on Windows), when it can be created and written. It is
   numba's ``config.CACHE_DIR`` only while mjdob's functions are decorated, not the
   environment, so other numba code in the process keeps its own caches;
4. else no cache: the kernels compile in memory, in every run. Never a shared temporary
   folder: numba's cache files are pickles, and loading one that another user planted
   would run their code.

:func:`compiled` compiles a kernel's entry function (or loads it from the cache) before it
runs, so that a compiler failure is told from a failure of the run: it raises
:class:`KernelUnavailable`, after which ``engine="auto"`` runs the numpy loop (see
:func:`mjdob.sim.run`) and says so once on stderr. numba is imported only by the kernel
modules, so importing this module stays light.
"""
from __future__ import annotations

import functools
import os
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import one_line

#: per kernel module: the plant's name in notices, the first compile's seconds (CPU time
#: of a cold ``mjdob run <plant>-paper``, numba 0.68 on x86-64: 12, 11 and 4 s, rounded
#: up) and how many times slower the numpy loop runs the paper scenario (0.04 against
#: 1.1 s of CPU for 20 s of U-CAT, 0.17 against 1.5 s for 0.5 s of AMB, 0.19 against
#: 139 s for the 24 h of HVAC)
KERNELS = {"ucat": ("U-CAT", 15, 30), "amb": ("AMB", 15, 10), "hvac": ("HVAC", 5, 700),
           "filters": ("OU noise filter", 2, 1),
           # the composed loop (kernels/composed.py): 23-28 s cold at load 5-8 here; the
           # double integrator's generic loop 49-55x its CPU time (scripts/bench.py)
           "composed": ("composed-loop", 30, 50)}
#: a first dispatch still running after this long is compiling (a cache load of the
#: largest kernel takes 0.2 s of CPU, 1 s on a busy machine); only then the notice shows
NOTICE_AFTER = 2.0

#: False: no compile notice (the command line's --quiet); the fallback's line stays
compile_notices = True


class KernelUnavailable(RuntimeError):
    """A compiled kernel cannot run here (numba missing or broken, compiling failed,
    MuJoCo's library not found); the message says why, on one line."""

    def __init__(self, message: str):
        super().__init__(one_line(message))


def user_cache_dir() -> Path | None:
    """mjdob's folder for numba's cache in the user's cache folder (None: no home)."""
    if os.name == "nt":
        base = os.environ.get("LOCALAPPDATA")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or None
        if base is None:
            home = os.path.expanduser("~")
            base = None if home == "~" else os.path.join(home, ".cache")
    return Path(base, "mjdob", "numba") if base else None


def _writable(folder: Path) -> bool:
    """Whether numba could cache in ``folder``: its own test (create, write a file)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
        return True
    except OSError:
        return False


_CHOICE: tuple[bool, str | None] | None = None


def cache_choice() -> tuple[bool, str | None]:
    """``(cache, folder)``: cache on disk or not, and the folder to give numba (None: its
    own choice, the user's NUMBA_CACHE_DIR or ``__pycache__``); made once per process."""
    global _CHOICE
    if _CHOICE is None:
        user = user_cache_dir()
        if os.environ.get("NUMBA_CACHE_DIR") or _writable(Path(__file__).with_name(
                "__pycache__")):
            _CHOICE = (True, None)
        elif user is not None and _writable(user):
            _CHOICE = (True, str(user))
        else:
            _CHOICE = (False, None)
    return _CHOICE


@contextmanager
def _cache_dir(folder: str | None):
    """numba's cache folder is ``folder`` while functions are decorated (None: as is)."""
    if folder is None:
        yield
        return
    from numba.core import config
    before = config.CACHE_DIR
    config.CACHE_DIR = folder
    try:
        yield
    finally:
        config.CACHE_DIR = before


#: the sources compiled kernels are made of: the kernels and the component modules whose
#: tick functions they call (mjdob/sensors, actuators, drift)
DEPENDENCIES = ("kernels/*.py", "sensors.py", "actuators.py", "drift.py",
                "observers/bdo_tick.py", "observers/eso_tick.py", "plants/ucat_flow.py",
                "pose_reference_tick.py", "controllers/conditioning_tick.py",
                "controllers/fl_tick.py")


@functools.cache
def dependency_stamp() -> tuple:
    """(file, mtime, size) of every source in :data:`DEPENDENCIES`, read once per process
    (every kernel function is decorated with it; the modules are loaded by then).

    numba keys a cached function on its own file's stamp only: a kernel that calls a tick
    function of mjdob/sensors.py would keep the old compiled call after an edit of that
    file. Each cached kernel function's stamp is therefore its own and this one."""
    root = Path(__file__).resolve().parent.parent
    out = []
    for pattern in DEPENDENCIES:
        for path in sorted(root.glob(pattern)):
            st = path.stat()
            out.append((path.relative_to(root).as_posix(), st.st_mtime, st.st_size))
    return tuple(out)


def _stamp_dependencies(dispatcher) -> bool:
    """Make ``dispatcher``'s cache index carry :func:`dependency_stamp` (numba's
    IndexDataCacheFile keeps the stamp it compares on load); False where this numba
    keeps it elsewhere (the caller then compiles without a cache)."""
    try:
        cache_file = dispatcher._cache._cache_file
        cache_file._source_stamp = (cache_file._source_stamp, dependency_stamp())
        return True
    except (AttributeError, OSError):
        return False


def jit(fn):
    """``numba.njit(cache=..., nogil=True)`` with the cache of :func:`cache_choice`: what
    every kernel function is compiled with (nogil: member threads run at once); a cached
    function is recompiled when any of :data:`DEPENDENCIES` changes."""
    import numba
    cache, folder = cache_choice()
    if cache:
        with _cache_dir(folder):
            try:
                dispatcher = numba.njit(cache=True, nogil=True)(fn)
            except RuntimeError:   # "no locator available": the choice was wrong after all
                dispatcher = None
        if dispatcher is not None and _stamp_dependencies(dispatcher):
            return dispatcher
    return numba.njit(cache=False, nogil=True)(fn)


def why(err: BaseException) -> str:
    """An exception in one short line: its type and the first line of its message (numba's
    compiler errors run to dozens of lines)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return f"{type(err).__name__}: {lines[0]}" if lines else type(err).__name__


def _say(text: str) -> None:
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):   # stderr is gone: nothing to tell
        pass


def _compile_notice(text: str) -> None:
    if compile_notices:
        _say(text)


_TOLD: set[str] = set()


def generic_loop(kernel: str, reason: str, like: str | None = None) -> None:
    """Say once per kernel, reason and process that runs leave the compiled loop, why,
    and what that costs (off with ``compile_notices``, the command line's --quiet; the
    engine is in every Result and summary.json either way). A plant without figures of
    its own is quoted with those of the loop ``like`` it (the composed loop)."""
    key = f"{kernel}: {reason}"
    if compile_notices and key not in _TOLD:
        _TOLD.add(key)
        label, _, slower = KERNELS.get(kernel) or (kernel, 0, KERNELS[like][2] if like else 10)
        _say(f"mjdob: {label} runs with {reason} take the generic loop, about {slower}x "
             "slower than the compiled one")


def unavailable(kernel: str, err: BaseException | str) -> None:
    """Say once per kernel and process that the numpy loop runs instead, why, and what
    that costs."""
    if kernel not in _TOLD:
        _TOLD.add(kernel)
        label, _, slower = KERNELS.get(kernel, (kernel, 0, 10))
        text = err if isinstance(err, str) else why(err)
        _say(f"mjdob: compiled kernels unavailable ({one_line(text)}); running the numpy "
             f"loop, about {slower}x slower for {label}")


#: (function, argument kinds) already compiled or loaded: numba.typeof of a kernel's 60
#: arguments costs 2 ms a call, a fifth of a 20-s U-CAT run's fixed cost
_READY: set = set()


def _kinds(args: tuple) -> tuple:
    """What numba's typing of ``args`` depends on, cheaply: an array's dtype, rank,
    layout and writeability; a scalar's type (an int's also whether it fits in int64)."""
    out = []
    for a in args:
        if isinstance(a, np.ndarray):
            layout = "C" if a.flags.c_contiguous else "F" if a.flags.f_contiguous else "A"
            out.append((a.dtype.str, a.ndim, layout, a.flags.writeable, a.flags.aligned))
        elif isinstance(a, int) and not isinstance(a, bool):
            out.append((int, -2**63 <= a < 2**63))
        else:
            out.append(type(a) if not hasattr(a, "dtype") else (type(a), str(a.dtype)))
    return tuple(out)


def _drop_stale_index(dispatcher) -> bool:
    """Remove the unreadable cache indexes beside ``dispatcher``'s: numba unpickles an
    index (its signatures name the argument types' modules, e.g. a record type's) before
    it compares the source stamp, so a module renamed since an index was written raises
    instead of recompiling (the kernel's own index or a callee's). False where none was
    removed."""
    import pickle
    try:
        folder = Path(dispatcher._cache._cache_file._index_path).parent
    except AttributeError:
        return False
    dropped = False
    for path in folder.glob("*.nbi"):
        try:
            with open(path, "rb") as f:
                pickle.load(f)            # numba's version
                pickle.loads(f.read())    # (stamp, overloads): the types' modules
        except (ImportError, AttributeError, pickle.UnpicklingError, EOFError):
            path.unlink(missing_ok=True)
            dropped = True
        except OSError:
            continue
    return dropped


def compiled(fn, args: tuple, kernel: str) -> None:
    """Compile ``fn`` (a :func:`jit` function) for ``args``, or load it from the cache,
    before it is called with them; say so first when that takes long (a compile, not a
    cache load). Raises :class:`KernelUnavailable` when numba cannot compile it."""
    key = (fn, _kinds(args))
    if key in _READY:
        return
    import numba
    try:
        sig = tuple(numba.typeof(a) for a in args)   # the types a call dispatches on
    except Exception as err:   # an argument numba cannot type: a bug
        raise KernelUnavailable(f"{kernel} kernel: {why(err)}") from err
    if not hasattr(fn, "overloads") or sig in fn.overloads:   # NUMBA_DISABLE_JIT, or done
        _READY.add(key)
        return
    label, seconds, _ = KERNELS.get(kernel, (kernel, 30, 0))
    if cache_choice()[0]:
        text = (f"mjdob: compiling the {label} kernel once (about {seconds} s); later runs "
                "load it from the cache")
    else:
        text = (f"mjdob: compiling the {label} kernel (about {seconds} s; no writable cache "
                "folder, so every run compiles; NUMBA_CACHE_DIR names one)")
    timer = threading.Timer(NOTICE_AFTER, _compile_notice, (text,))
    timer.daemon = True
    timer.start()
    try:
        try:
            fn.compile(sig)
        except (ImportError, AttributeError):
            if not _drop_stale_index(fn):
                raise
            fn.compile(sig)       # a fresh compile, which writes a fresh index
    except Exception as err:   # numba's typing, lowering, LLVM, cache I/O
        raise KernelUnavailable(f"compiling the {label} kernel failed: {why(err)}") from err
    finally:
        timer.cancel()
    _READY.add(key)
