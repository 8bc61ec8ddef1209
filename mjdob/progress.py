"""One progress layer for every long command (tqdm): runs done of a total, with the rate and
the time left measured from the runs finished so far ("?" before the first), on stderr.

On a terminal it is one live line, redrawn at most twice a second. Elsewhere (a log file,
a pipe, CI) it writes whole lines: none for a command done within 10 s, then one at most
every 10 s and a last one at the end, each flushed.

A command opens a :func:`bar` and either updates it itself (a sweep's chunks, a suite's
studies) or makes it the *current* bar (``with bar(...) as b, b.current():``): every run
this process then finishes, through :func:`mjdob.run` or :func:`mjdob.run_batch`, counts
on it (:func:`runs_done`), a batch in fractions of a run as its ticks go, so that margin,
period and compare-observers need no hook of their own. Messages of the ``mjdob`` logger
go through :func:`write_line`, which puts them above a live line instead of through it.

tqdm rather than rich: the same rate/ETA line for ~80 kB and no dependency, where rich
brings ~4 MB (pygments, markdown-it) into every install, cluster workers included.
"""
from __future__ import annotations

import contextlib
import contextvars
import math
import shutil
import sys
import threading

#: plain lines: at most one per this many seconds, none before it (a short command is quiet)
LOG_EVERY = 10.0
#: a live line: redrawn at most this often
TTY_EVERY = 0.5

_current: contextvars.ContextVar = contextvars.ContextVar("mjdob_progress", default=None)
_lock = threading.RLock()


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class _Lines:
    """A file for tqdm that turns its carriage-return redraws into whole, flushed lines (a
    line the same as the last one, tqdm's repeat at close, is dropped)."""

    def __init__(self, stream):
        self.stream, self.last = stream, None

    def write(self, text: str) -> None:
        for line in text.replace("\r", "\n").split("\n"):
            line = line.rstrip()
            if line and line != self.last:
                self.last = line
                self.stream.write(line + "\n")
        self.flush()

    def flush(self) -> None:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            self.stream.flush()


def _tqdm_class():
    from tqdm import tqdm

    class Tqdm(tqdm):
        """tqdm with the count shown in whole runs (a batch moves in fractions)."""

        @property
        def format_dict(self):
            d = super().format_dict
            d["n_fmt"] = str(math.floor(d["n"] + 1e-9))
            if d["total"] is not None:
                d["total_fmt"] = str(math.floor(d["total"] + 1e-9))
            return d
    return Tqdm


class Bar:
    """Runs done of ``total`` (None: not known beforehand, then no percentage or time left).

    ``update(n)`` adds finished runs (fractions allowed), ``to(done)`` sets the count,
    ``bar(done, total)`` is the ``progress(done, total)`` callback the library takes. The
    counts started with (``initial``; with ``first_is_kept``, the first ``done`` given, as
    a sweep reports the runs its --resume keeps) do not count towards the rate."""

    def __init__(self, desc: str, total: float | None = None, unit: str = "run",
                 initial: float = 0, stream=None, enabled: bool = True,
                 first_is_kept: bool = False):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = _isatty(self.stream)
        self.desc, self.unit, self.enabled = desc, unit, enabled
        self.first_is_kept = first_is_kept
        self._bar, self._called = None, False
        if enabled:
            self._open(total, initial)

    def _format(self, total) -> str:
        if total is None:
            return "{desc}: {n_fmt} {unit}s, {elapsed} elapsed, {rate_fmt}{postfix}"
        if self.tty:   # short enough for 80 columns
            return ("{desc}: |{bar:10}| {n_fmt}/{total_fmt} {unit}s {percentage:3.0f}%, "
                    "{elapsed} elapsed, {remaining} left, {rate_fmt}{postfix}")
        return ("{desc}: {n_fmt}/{total_fmt} {unit}s ({percentage:3.0f}%), {elapsed} elapsed, "
                "{remaining} left, {rate_fmt}{postfix}")

    def _open(self, total, initial) -> None:
        self._lines = _Lines(self.stream)
        self._bar = _tqdm_class()(
            total=total, initial=initial, desc=self.desc, unit=self.unit,
            file=self.stream if self.tty else self._lines,
            bar_format=self._format(total),
            smoothing=0,     # the mean rate since the start: runs come in uneven bursts
            mininterval=TTY_EVERY if self.tty else LOG_EVERY,
            maxinterval=TTY_EVERY if self.tty else LOG_EVERY,
            delay=0 if self.tty else LOG_EVERY, leave=True,
            # a terminal that reports no size (0 x 0, e.g. script(1)) would hide the line
            ncols=shutil.get_terminal_size().columns if self.tty else None,
            nrows=shutil.get_terminal_size().lines if self.tty else None)
        # a line also while nothing finishes (a kernel compiling, a long batch): the
        # elapsed time moves on a terminal, and a log shows the command is alive
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._heartbeat, daemon=True,
                                      name="mjdob-progress-beat")
        self._beat.start()

    def _heartbeat(self) -> None:
        every = max(0.05, 1.0 if self.tty else LOG_EVERY)
        while not self._stop.wait(every):
            with _lock:
                bar = self._bar
                if bar is None or bar.disable:
                    return
                if bar._time() - max(bar.last_print_t, bar.start_t) >= every * 0.99:
                    bar.refresh()

    # ---- counting ------------------------------------------------------------------------
    def update(self, n: float = 1) -> None:
        if self._bar is not None and n:
            with _lock:
                self._bar.update(n)

    def to(self, done: float) -> None:
        if self._bar is not None:
            self.update(done - self._bar.n)

    def set_total(self, total: float | None) -> None:
        if self._bar is not None and total is not None and total != self._bar.total:
            with _lock:
                self._bar.total = total
                self._bar.bar_format = self._format(total)

    def note(self, what: str) -> None:
        """What is running or just finished, shown after the counts."""
        if self._bar is not None:
            with _lock:
                self._bar.set_postfix_str(f"[{what}]", refresh=False)

    def __call__(self, done: float, total: float | None = None) -> None:
        if total is not None:
            self.set_total(total)
        if self._bar is not None and self.first_is_kept and not self._called and done:
            # the first count (runs a --resume keeps) is where this bar starts: not a rate
            with _lock:
                self._bar.n = self._bar.initial = self._bar.last_print_n = done
        self._called = True
        self.to(done)

    @property
    def n(self) -> float:
        return self._bar.n if self._bar is not None else 0.0

    @property
    def total(self) -> float | None:
        return self._bar.total if self._bar is not None else None

    # ---- the current bar -----------------------------------------------------------------
    @contextlib.contextmanager
    def current(self):
        """Runs finished in this process (and its threads started inside) count here."""
        token = _current.set(self)
        try:
            yield self
        finally:
            _current.reset(token)

    def _stop_beat(self) -> None:
        if self._bar is not None:
            self._stop.set()
            if self._beat is not threading.current_thread():
                self._beat.join()

    def close(self) -> None:
        self._stop_beat()
        if self._bar is not None:
            with _lock:
                if not self.tty:
                    # a log gets the last count once, if the command took LOG_EVERY or more
                    took = self._bar._time() - self._bar.start_t
                    if took >= LOG_EVERY and (self._lines.last is None or
                                              self._bar.last_print_n != self._bar.n):
                        self._bar.refresh()
                    self._bar.disable = True     # tqdm's own line at close: a repeat
                self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        elif self._bar is not None:   # interrupted: no final line claiming an end
            self._stop_beat()
            with _lock:
                if not self.tty:
                    self._bar.disable = True
                self._bar.close()
            self._bar = None
        return False


def bar(desc: str, total: float | None = None, **kw) -> Bar:
    """A :class:`Bar` on stderr (see the module)."""
    return Bar(desc, total, **kw)


def runs_done(n: float) -> None:
    """``n`` runs (or fractions) finished in this process: counted on the current bar, if
    any. Called by :func:`mjdob.run` and :func:`mjdob.run_batch`."""
    b = _current.get()
    if b is not None:
        b.update(n)


def active() -> bool:
    """A current bar takes runs_done (a batch then reports its fractions)."""
    return _current.get() is not None


def write_line(text: str, stream=None) -> None:
    """``text`` as a line of its own on stderr, above a live progress line (which redraws)."""
    stream = stream if stream is not None else sys.stderr
    try:
        if _isatty(stream):
            from tqdm import tqdm
            with _lock:
                tqdm.write(text, file=stream)
        else:
            stream.write(text + "\n")
        stream.flush()
    except (OSError, ValueError):
        pass   # stderr itself is gone


class FolderWatch:
    """Counts on ``b`` the runs another process finishes, as ``count()`` (e.g. result files
    written) grows, polled every ``every`` seconds in a thread until the block ends."""

    def __init__(self, b: Bar, count, every: float = 0.5):
        self.b, self.count, self.every = b, count, every
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True, name="mjdob-progress")

    def _poll(self) -> None:
        while not self._stop.wait(self.every):
            with contextlib.suppress(OSError):
                self.b.to(max(self.b.n, self.count()))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        return False

