"""Result of one run: labelled arrays, the scenario spec, status and metrics; save and load.

Arrays (one row per controller tick, ``T`` rows):

================  ==================================================================
``t``             time, s (T,)
``x``             true state, nominal model's order and units (T, n)
``y``             measurements as the observer and controller saw them (T, p); when they are
                  the true state itself (full state measured, no noise) ``y`` is ``x``
                  and is stored once
``u``             input applied over the following period, after actuator limits (T, m)
``saturated``     1 where an input was at an actuator limit (T, m), uint8
``d``             injected disturbance in its channels' units (T, nd)
``d_dot``         analytic time derivative of ``d`` (deterministic terms only) (T, nd)
``w``             true disturbance in the nominal model's units (T, rho)
``w_hat``         estimates w, w', ... (T, rho*k); zero columns when no observer runs
``x_hat``         observer's state estimate where it gives one (T, n_hat)
``z``             true controlled outputs (T, q)
``y_ref``         their reference (T, q)
``event``         1 at ticks where an event-based controller replanned (T,), uint8
``event_times``   times of those events, s (E,)
``extra``         plant-specific per-tick values, see ``signals['extra']`` (T, ne)
``u_cmd``         only with an ``actuator`` spec: the command the observer got (T, m); ``u``
                  is then what the plant got (range, rate, delay applied)
``theta``         only with drift: the drifting true parameters (T, np), docs/DRIFT.md
``plan``          only with event-based control (19)-(20): the planned flat outputs y_r(t_k)
                  the event test compared with (the plan in force before any replan at t_k)
                  (T, n_out)
``deviation``     only with event-based control: the norm ``||y - y_r||`` compared with
                  ``controller.eps`` (T, 1); an event at t_k is ``deviation > eps`` (with
                  ``min_dwell``, also ``t_k - t_e >= min_dwell``)
================  ==================================================================

A run may keep only every k-th tick (``record_period`` in the spec, and always the last):
rows are then the kept ticks, and the metrics weigh each row by the time to the next.

Files: :meth:`Result.save` writes ``result.npz`` (the arrays) and ``summary.json`` (spec,
status, labels and units, metrics by signal label with their units, the engine that ran
the loop) as one unit: both
carry the same random ``pair`` id, writers into one folder take turns (a lock on the
folder), each file is written to a temporary name and renamed, and no temporary file is
left on any exit (an error, a failed rename, Ctrl-C or SIGTERM). The JSON is strict (NaN
and infinities are ``null``). :meth:`Result.load` checks what it reads — the files are
there and parse, every array is present with the recorded number of rows and columns,
the two files are from the same save, the status is one of ``ok`` / ``failed`` — and
raises :class:`~mjdob.errors.ResultError` with one line otherwise.
"""
from __future__ import annotations

import json
import math
import os
import re
import signal
import tempfile
import threading
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import ResultError
from .plants.base import Signals
from .validation import is_real, show, strict_json

ARRAYS = ("t", "x", "y", "u", "saturated", "d", "d_dot", "w", "w_hat", "x_hat", "z", "y_ref",
          "event", "extra")
#: arrays only some runs have: ``u_cmd``, the command, where an actuator spec makes the
#: applied ``u`` differ from it (mjdob/actuators.py); ``theta``, the drifting true
#: parameters (mjdob/drift.py); ``plan`` and ``deviation``, what the event test of
#: event-based control compared (mjdob/events.py)
OPTIONAL = ("u_cmd", "theta", "plan", "deviation")
#: arrays of one value per row; every other array has one column per signal label
_ONE_D = ("t", "event")
STATUSES = ("ok", "failed")
#: summary.json layout: 2 = metrics by label with units, pair id shared with result.npz
FORMAT = 2
_PAIR = "pair"
#: a summary.json larger than this is not one mjdob wrote
_MAX_SUMMARY = 64 * 2**20


class Labelled(list):
    """The values of one metric, one per signal of an array (a list, so ``m[0]`` and numpy
    work as before), with the signals' ``labels`` and the value's ``units``; ``m["x2"]``
    is the value of signal x2."""

    def __init__(self, values, labels, units):
        super().__init__(values)
        self.labels, self.units = tuple(labels), tuple(units)

    def __getitem__(self, key):
        if isinstance(key, str):
            if key not in self.labels:
                raise KeyError(f"no signal {key!r}; signals: {', '.join(self.labels)}")
            key = self.labels.index(key)
        return super().__getitem__(key)

    def by_label(self) -> dict[str, dict[str, Any]]:
        return {lab: {"value": v, "unit": u} for lab, v, u in zip(self.labels, self, self.units)}


class LabelledArray(np.ndarray):
    """A metric's values as a numpy array, one per signal, with the signals' ``labels`` and
    the values' ``units``: ``m["x2"]`` is signal x2's value, ``m[0]`` and numpy work as on
    a plain array. Arithmetic and slicing give plain arrays (their labels would no longer
    say what the numbers are)."""

    def __new__(cls, values, labels, units):
        obj = np.asarray(values, dtype=float).view(cls)
        obj.labels, obj.units = tuple(labels), tuple(units)
        return obj

    def __array_finalize__(self, obj):
        self.labels = getattr(obj, "labels", ())
        self.units = getattr(obj, "units", ())

    def __array_wrap__(self, arr, context=None, return_scalar=False):
        arr = np.asarray(arr)
        return arr[()] if return_scalar else arr

    def __getitem__(self, key):
        if isinstance(key, str):
            if key not in self.labels:
                raise KeyError(f"no signal {key!r}; signals: {', '.join(self.labels)}")
            key = self.labels.index(key)
        return np.asarray(self)[key]

    def by_label(self) -> dict[str, dict[str, Any]]:
        return {lab: {"value": float(v), "unit": u}
                for lab, v, u in zip(self.labels, np.asarray(self), self.units)}

    def __repr__(self) -> str:
        return "LabelledArray(" + ", ".join(f"{lab}={_num(v)} {u}".rstrip() for lab, v, u
                                             in zip(self.labels, np.asarray(self),
                                                    self.units)) + ")"

    def __reduce__(self):   # pickles (worker processes) keep the labels
        return (LabelledArray, (np.asarray(self), self.labels, self.units))


def _num(v) -> str:
    """A number for a repr: 4 significant digits."""
    try:
        return f"{float(v):.4g}"
    except (TypeError, ValueError):
        return str(v)


class Count(int):
    """A whole-number metric (e.g. the number of events) with its label and unit."""

    def __new__(cls, value, label: str = "events", unit: str = "1"):
        obj = super().__new__(cls, value)
        obj.labels, obj.units = (label,), (unit,)
        return obj

    def by_label(self) -> dict[str, dict[str, Any]]:
        return {self.labels[0]: {"value": int(self), "unit": self.units[0]}}


@dataclass
class Result:
    arrays: dict[str, np.ndarray]
    signals: dict[str, Signals]
    spec: dict[str, Any]
    status: str = "ok"             # "ok" or "failed"
    failure: str = ""              # what went wrong, for failed runs
    metrics: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    #: arrays that are another array itself (``{"y": "x"}``): stored once
    aliases: dict[str, str] = field(default_factory=dict)
    #: what ran the loop: "kernel" (a plant's own compiled kernel, :mod:`mjdob.kernels`),
    #: "composed" (the loop composed from a plant's declared ticks, kernels/composed.py)
    #: or "numpy" (also where neither could be compiled); "" in folders saved before it
    #: was recorded
    engine: str = ""

    def __post_init__(self):
        for name, target in self.aliases.items():
            self.arrays[name] = self.arrays[target]

    def alias(self, name: str, target: str) -> None:
        """Make array ``name`` the array ``target`` (same object; saved once)."""
        self.aliases[name] = target
        self.arrays[name] = self.arrays[target]

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        if name == "event_times":
            return arrays["t"][arrays["event"] > 0]
        raise AttributeError(name)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def name(self) -> str:
        return self.spec.get("name", "")

    def column(self, array: str, label: str) -> np.ndarray:
        """One column by its label, e.g. ``result.column("x", "x1")``."""
        labels = self.signals[array].labels
        if label not in labels:
            raise KeyError(f"{array}: no column {label!r}; columns: {', '.join(labels)}")
        return self.arrays[array][:, labels.index(label)]

    # ---- notebooks -----------------------------------------------------------------------
    #: the metrics a repr shows (every metric is in ``metrics``)
    KEY_METRICS = ("rms_tracking_error", "max_tracking_error", "rms_estimation_error")

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self.arrays) | {"event_times"})

    def _signal_list(self) -> list[tuple[str, str, str, str]]:
        """(array, shape, labels, units) of each array."""
        out = []
        for name, a in self.arrays.items():
            sig = self.signals.get(name)
            labels = ", ".join(sig.labels) if sig is not None else ""
            units = ", ".join(sig.units) if sig is not None else ""
            shape = "x".join(str(n) for n in np.shape(a))
            out.append((name + (f" (= {self.aliases[name]})" if name in self.aliases else ""),
                        shape, labels, units))
        return out

    def _key_metrics(self) -> list[tuple[str, str]]:
        out = []
        for name in self.KEY_METRICS:
            m = self.metrics.get(name)
            if hasattr(m, "labels") and len(m):
                out.append((name, ", ".join(f"{lab} {_num(v)} {u}".rstrip()
                                            for lab, v, u in zip(m.labels, m, m.units))))
        return out

    def _headline(self) -> str:
        t = self.arrays.get("t", np.zeros(0))
        span = f", t {_num(t[0])}..{_num(t[-1])} s" if len(t) else ""
        engine = f", {self.engine}" if self.engine else ""
        status = self.status + (f" ({self.failure})" if self.failure else "")
        return f"{self.name!r}: {status}{engine}, {len(t)} rows{span}"

    def __repr__(self) -> str:
        lines = [f"<mjdob.Result {self._headline()}",
                 "  signals: " + ", ".join(f"{n}[{lab}]" if lab and lab != n else n
                                            for n, _, lab, _ in self._signal_list())]
        lines += [f"  {name}: {text}" for name, text in self._key_metrics()]
        return "\n".join(lines) + ">"

    def _repr_html_(self) -> str:
        from html import escape
        rows = "".join(f"<tr><td><code>{escape(n)}</code></td><td>{escape(sh)}</td>"
                       f"<td>{escape(lab)}</td><td>{escape(u)}</td></tr>"
                       for n, sh, lab, u in self._signal_list())
        mets = "".join(f"<tr><td>{escape(n)}</td><td colspan='3'>{escape(t)}</td></tr>"
                       for n, t in self._key_metrics())
        return (f"<div><b>mjdob.Result</b> {escape(self._headline())}<table>"
                "<tr><th>array</th><th>shape</th><th>signals</th><th>units</th></tr>"
                f"{rows}{mets}</table></div>")

    def to_pandas(self, arrays=None):
        """The recorded arrays as a ``pandas.DataFrame`` (extra ``mjdob[notebook]``).

        Parameters
        ----------
        arrays : list of str, optional
            Which arrays (default all with columns, e.g. ``["x", "z", "y_ref"]``).

        Returns
        -------
        pandas.DataFrame
            Index ``t`` (s), one row per recorded tick; columns ``(array, signal)``
            (``df["x"]["x1"]``); ``df.attrs["units"][("x", "x1")]`` is the unit, and
            ``attrs`` holds scenario, status, failure and engine.
        """
        from .tables import result_frame
        return result_frame(self, arrays)

    def to_xarray(self, arrays=None):
        """The recorded arrays as an ``xarray.Dataset`` (extra ``mjdob[notebook]``).

        Parameters
        ----------
        arrays : list of str, optional
            Which arrays (default all with columns).

        Returns
        -------
        xarray.Dataset
            One variable per array on dims ``("t", "<array>_signal")``, the signal labels
            as that dim's coordinate and their units as ``<array>_units``; ``t`` in s.
        """
        from .tables import result_dataset
        return result_dataset(self, arrays)

    # ---- files -------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """What ``summary.json`` holds (strict JSON once NaN become null)."""
        metrics = {k: (v.by_label() if hasattr(v, "by_label") else v)
                   for k, v in self.metrics.items()}
        return {
            "format": FORMAT, "name": self.name, "status": self.status,
            "failure": self.failure, "spec": self.spec,
            "columns": {k: {"labels": list(s.labels), "units": list(s.units)}
                        for k, s in self.signals.items()},
            "metrics": metrics, "versions": self.versions,
            "n_ticks": int(self.arrays["t"].shape[0]), "aliases": self.aliases,
            "engine": self.engine,
        }

    def save(self, out_dir: str | Path) -> Path:
        """Write ``result.npz`` and ``summary.json`` into ``out_dir`` as one unit (see the
        module docstring)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        pair = uuid.uuid4().hex
        arrays = {k: v for k, v in self.arrays.items() if k not in self.aliases}
        arrays["event_times"] = self.event_times
        arrays[_PAIR] = np.array(pair)
        summary = self.summary()
        summary[_PAIR] = pair
        text = json.dumps(strict_json(summary), indent=2, allow_nan=False)
        with _folder_lock(out, exclusive=True), _sigterm_raises():
            _remove_stale(out)
            tmps: list[str] = []
            try:
                npz = _mkstemp(out, "result.npz", tmps)
                with open(npz, "wb") as fh:
                    np.savez_compressed(fh, **arrays)
                js = _mkstemp(out, "summary.json", tmps)
                with open(js, "wb") as fh:
                    fh.write(text.encode())
                # the npz first: a crash between the renames leaves a pair whose ids differ,
                # which load reports
                _replace(npz, out / "result.npz", tmps)
                _replace(js, out / "summary.json", tmps)
            finally:
                for tmp in tmps:
                    _unlink(tmp)
        return out

    @classmethod
    def load(cls, out_dir: str | Path) -> "Result":
        """Read a folder written by :meth:`save`, checking it (ResultError if it is not a
        complete, consistent result)."""
        if not isinstance(out_dir, (str, os.PathLike)):
            raise ResultError(f"Result.load: expected a folder path, got {show(out_dir)}")
        out = Path(out_dir)
        if not out.is_dir():
            raise ResultError(f"{out}: no such result folder" if not out.exists()
                              else f"{out}: not a folder (a result is a folder holding "
                                   "result.npz and summary.json)")
        with _folder_lock(out, exclusive=False):
            summary = _read_summary(out)
            arrays = _read_npz(out)
        return _checked(cls, out, summary, arrays)


# ---- writing ------------------------------------------------------------------------------
_STALE = re.compile(r"^\.(result\.npz|summary\.json)\..*\.tmp$")


def _mkstemp(folder: Path, name: str, tmps: list[str]) -> str:
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
    tmps.append(tmp)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; use the umask
    return tmp


def _replace(tmp: str, path: Path, tmps: list[str]) -> None:
    os.replace(tmp, path)
    tmps.remove(tmp)


def _unlink(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def _remove_stale(folder: Path) -> None:
    """Temporary files of a save that was killed (SIGKILL, power loss): no live writer
    owns them while this one holds the folder's lock."""
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if _STALE.match(name):
            try:
                os.unlink(folder / name)
            except OSError:
                pass


@contextmanager
def _folder_lock(folder: Path, exclusive: bool) -> Iterator[None]:
    """An advisory lock on the folder itself (no lock file): saves take turns, and a load
    never reads between the two renames of a save. No-op where flock is unavailable."""
    try:
        import fcntl
        fd = os.open(folder, os.O_RDONLY)
    except (ImportError, OSError):
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        except OSError:
            pass   # a file system without flock: the pair id still detects a mix-up
        yield
    finally:
        os.close(fd)


@contextmanager
def _sigterm_raises() -> Iterator[None]:
    """During a save, SIGTERM raises SystemExit (so the temporary files are removed on the
    way out) where it would otherwise kill the process on the spot. Only in the main
    thread and only if no handler is installed already (the CLI installs its own)."""
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class _atomic:
    """Context manager giving a temporary file that replaces ``path`` only on success; the
    temporary file is removed on every other exit (including a failed rename)."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self) -> Any:
        fd, name = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.",
                                    suffix=".tmp")
        self.fh = os.fdopen(fd, "wb")
        self.tmp = name
        return self.fh

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.fh.close()
            if exc_type is None:
                os.chmod(self.tmp, 0o666 & ~_umask())
                os.replace(self.tmp, self.path)
        finally:
            _unlink(self.tmp)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with _sigterm_raises(), _atomic(path) as fh:
        fh.write(data)


# ---- reading ------------------------------------------------------------------------------
def _read_summary(out: Path) -> dict[str, Any]:
    path = out / "summary.json"
    if not path.is_file():
        raise ResultError(f"{out}: no summary.json (not a folder written by 'mjdob run', or "
                          "the save did not finish)")
    try:
        if path.stat().st_size > _MAX_SUMMARY:
            raise ResultError(f"{path}: too large for a summary ({path.stat().st_size} bytes)")
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        raise ResultError(f"{path}: cannot read ({err.strerror or err})") from None
    except UnicodeDecodeError:
        raise ResultError(f"{path}: damaged (not UTF-8 text)") from None
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as err:
        where = f" at line {err.lineno}" if isinstance(err, json.JSONDecodeError) else ""
        raise ResultError(f"{path}: damaged or truncated (not valid JSON{where})") from None
    if not isinstance(data, dict):
        raise ResultError(f"{path}: not a result summary (expected a JSON object)")
    return data


def _read_npz(out: Path) -> dict[str, np.ndarray]:
    path = out / "result.npz"
    if not path.is_file():
        raise ResultError(f"{out}: no result.npz (the save did not finish, or the file was "
                          "removed)")
    try:
        # the file is opened here, so that it is closed also when numpy refuses it
        with open(path, "rb") as fh:
            data = np.load(fh, allow_pickle=False)
            if not hasattr(data, "files"):
                raise ResultError(f"{path}: a single array, not a result archive")
            with data:
                return {k: np.asarray(data[k]) for k in data.files}
    except ResultError:
        raise
    except Exception as err:  # noqa: BLE001  (any failure to parse the file: it is damaged)
        raise ResultError(f"{path}: damaged, truncated or not a numpy archive "
                          f"({type(err).__name__}: {show(str(err))})") from None


def _checked(cls, out: Path, summary: dict, arrays: dict[str, np.ndarray]) -> Result:
    """The Result that ``summary`` and ``arrays`` describe, after checking they agree."""
    def bad(msg: str) -> ResultError:
        return ResultError(f"{out}: {msg}")

    for key in ("status", "spec", "columns", "n_ticks"):
        if key not in summary:
            raise bad(f"summary.json has no {key!r} (not a result summary)")
    status, failure = summary["status"], summary.get("failure", "")
    if status not in STATUSES:
        raise bad(f"summary.json: status must be one of {', '.join(STATUSES)}, "
                  f"got {show(status)}")
    if not isinstance(failure, str):
        raise bad(f"summary.json: failure must be text, got {show(failure)}")
    spec = summary["spec"]
    if not isinstance(spec, dict):
        raise bad(f"summary.json: spec must be a table, got {show(spec)}")
    for key in ("name", "plant"):
        if not isinstance(spec.get(key), str):
            raise bad(f"summary.json: spec.{key} must be text, got {show(spec.get(key))}")
    T = spec.get("dt_control")
    if not is_real(T) or not math.isfinite(T) or T <= 0:
        raise bad(f"summary.json: spec.dt_control must be a number > 0, got {show(T)}")
    rp = spec.get("record_period", 0.0)
    if not is_real(rp) or not math.isfinite(rp) or rp < 0:
        raise bad(f"summary.json: spec.record_period must be a number >= 0, got {show(rp)}")
    n = summary["n_ticks"]
    if not isinstance(n, int) or isinstance(n, bool) or n < 0:
        raise bad(f"summary.json: n_ticks must be a whole number >= 0, got {show(n)}")
    signals = _columns(summary["columns"], bad)
    unlabelled = [k for k in ARRAYS if k not in signals]
    if unlabelled:
        raise bad(f"summary.json: columns has no labels for {', '.join(unlabelled)}")
    aliases = summary.get("aliases", {})
    if not isinstance(aliases, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in aliases.items()):
        raise bad(f"summary.json: aliases must map array names to array names, "
                  f"got {show(aliases)}")
    # the two files are from one save
    pair_json, pair_npz = summary.get(_PAIR), arrays.pop(_PAIR, None)
    pair_npz = str(pair_npz) if pair_npz is not None and pair_npz.ndim == 0 else pair_npz
    if pair_json is not None or pair_npz is not None:
        if pair_json != pair_npz:
            raise bad("result.npz and summary.json are from different saves (two writers, "
                      "or a save that was stopped between the two files); run it again")
    arrays.pop("event_times", None)
    for name, target in aliases.items():
        if name not in ARRAYS or target not in ARRAYS or target in aliases:
            raise bad(f"summary.json: alias {name!r} -> {target!r} does not name two arrays")
        if name in arrays:
            raise bad(f"result.npz holds {name!r}, which summary.json says is {target!r}")
    unknown = sorted(set(arrays) - set(ARRAYS) - set(OPTIONAL))
    if unknown:
        raise bad(f"result.npz holds unknown arrays {', '.join(unknown)} (not a result "
                  "written by mjdob)")
    unlabelled = [k for k in OPTIONAL if k in arrays and k not in signals]
    if unlabelled:
        raise bad(f"summary.json: columns has no labels for {', '.join(unlabelled)}")
    missing = [k for k in ARRAYS if k not in arrays and k not in aliases]
    if missing:
        raise bad(f"result.npz has no {', '.join(missing)} (damaged, or not a result)")
    for k, a in arrays.items():
        if a.dtype.kind not in "biuf":
            raise bad(f"result.npz: {k} holds {a.dtype} values, not numbers")
    full = {**arrays, **{name: arrays[target] for name, target in aliases.items()}}
    for k, a in full.items():
        want = 1 if k in _ONE_D else 2
        if a.ndim != want:
            raise bad(f"result.npz: {k} has {a.ndim} dimension(s), expected {want}")
        if a.shape[0] != n:
            raise bad(f"result.npz: {k} has {a.shape[0]} rows but summary.json records {n} "
                      "(the files do not belong together)")
        if want == 2 and a.shape[1] != len(signals[k]):
            raise bad(f"result.npz: {k} has {a.shape[1]} columns but summary.json labels "
                      f"{len(signals[k])}")
    t = arrays["t"]
    if n and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
        raise bad("result.npz: t is not a finite, increasing time line")
    if status == "ok" and n == 0:
        raise bad("summary.json says ok, but no row was recorded")
    metrics = _metrics(summary.get("metrics", {}), bad)
    versions = summary.get("versions", {})
    if not isinstance(versions, dict):
        raise bad(f"summary.json: versions must be a table, got {show(versions)}")
    engine = summary.get("engine", "")   # absent: saved before the engine was recorded
    if not isinstance(engine, str):
        raise bad(f"summary.json: engine must be text, got {show(engine)}")
    return cls(arrays=arrays, signals=signals, spec=spec, status=status, failure=failure,
               metrics=metrics, versions=versions, aliases=dict(aliases), engine=engine)


def _columns(columns: Any, bad) -> dict[str, Signals]:
    if not isinstance(columns, dict):
        raise bad(f"summary.json: columns must be a table, got {show(columns)}")
    out = {}
    for k, v in columns.items():
        labels = v.get("labels") if isinstance(v, dict) else None
        units = v.get("units") if isinstance(v, dict) else None
        if not (isinstance(labels, list) and isinstance(units, list)
                and len(labels) == len(units)
                and all(isinstance(x, str) for x in labels + units)):
            raise bad(f"summary.json: columns.{k} must hold equally long lists of labels and "
                      "units")
        out[k] = Signals(tuple(labels), tuple(units))
    return out


def _metrics(metrics: Any, bad) -> dict[str, Any]:
    """Labelled metrics back from summary.json (null -> NaN); older bare lists as they are."""
    if not isinstance(metrics, dict):
        raise bad(f"summary.json: metrics must be a table, got {show(metrics)}")
    out: dict[str, Any] = {}
    for name, v in metrics.items():
        if not (isinstance(v, dict) and v and all(
                isinstance(e, dict) and set(e) == {"value", "unit"} for e in v.values())):
            out[name] = v   # a bare value (format 1, or a metric of the user's own)
            continue
        values = []
        for lab, e in v.items():
            x = e["value"]
            if x is None:
                x = math.nan
            if not is_real(x) or not isinstance(e["unit"], str):
                raise bad(f"summary.json: metrics.{name}.{lab} must hold a number and a "
                          f"unit, got {show(e)}")
            values.append(x)
        labels, units = list(v), [e["unit"] for e in v.values()]
        if len(values) == 1 and isinstance(values[0], int):
            out[name] = Count(values[0], labels[0], units[0])
        else:
            out[name] = Labelled([float(x) for x in values], labels, units)
    return out


def versions() -> dict[str, str]:
    import mujoco
    import scipy

    from .version import __version__
    return {"mjdob": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "mujoco": mujoco.__version__}
