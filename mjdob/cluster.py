"""Sweeps on Dask distributed: ``mjdob sweep SPEC --out DIR --cluster ADDRESS | local:N``.

``ADDRESS`` is a running Dask scheduler (``tcp://HOST:PORT``); ``local:N`` starts a
``LocalCluster`` of N worker processes (one thread each, spawned by Dask's nannies) whose
scheduler, workers and dashboard listen on 127.0.0.1 only, and shuts it down when the
sweep ends, however it ends. Dask is an optional extra (``pip install 'mjdob[cluster]'``);
this module is imported only when ``--cluster`` is given, and it imports Dask only then.

A task is one chunk of runs through the batch engine (the ``rows`` function of
:mod:`mjdob.sweep` on the worker): scenario tables and run plans go out, rows (status,
failure, metrics) come back, never arrays. With ``--keep-results`` the worker itself writes
each run's result folder into ``DIR/results/``, so DIR must be one path that every worker
sees (shared storage). At most one task per worker thread is in flight, so a worker that
dies seldom holds more than the chunk it was running.

Faults (``docs/CLUSTER.md``; each is tested on loopback in ``tests/test_cluster.py``):

- a worker that dies while it runs a chunk (SIGKILL, out of memory, a lost machine): the
  scheduler runs the chunk again on another worker, up to its ``allowed-failures`` times
  (a ``local:N`` cluster: :data:`LOCAL_ALLOWED_FAILURES`); the rows are the same bits;
- a chunk that killed a worker more often than that (``KilledWorker``) is split in two
  and both halves are submitted again, down to single runs. A single run is submitted
  alone, with nothing else of the sweep in flight, so that a run that merely shared a
  dying worker is never taken for the culprit; if it still kills its workers it becomes
  a failed row (:func:`dead_row`). No other run is lost, and a poison run costs at most
  :func:`max_deaths` worker processes;
- the scheduler lost: :class:`SchedulerLost` (one line, exit 1). The finished chunks are
  already in ``DIR/parts``; ``--resume`` continues on any scheduler;
- Ctrl-C (or SIGTERM): the tasks in flight are cancelled, the client is closed and the
  ``LocalCluster`` this command started is shut down; finished chunks stay in ``DIR/parts``.

A run's row does not depend on the other runs of its chunk, so rows of split chunks are
the same bits as in a serial sweep too.
"""
from __future__ import annotations

import contextlib
import math
import uuid
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable, Iterator

from .errors import ConfigError

INSTALL = "--cluster needs Dask distributed, an optional extra: pip install 'mjdob[cluster]'"
#: a local:N cluster re-runs a chunk whose worker died once more before it is split
LOCAL_ALLOWED_FAILURES = 1
#: the protocols of a scheduler's address that Dask's comms take
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")
#: seconds to wait for a scheduler to answer (connecting) or to close (leaving)
CONNECT_TIMEOUT = 10.0
CLOSE_TIMEOUT = 10.0

Log = Callable[[str], None]


class SchedulerLost(ConnectionError):
    """The connection to the scheduler broke during a sweep (one line)."""


@dataclass(frozen=True)
class Target:
    """Where the sweep runs: a scheduler's address, or ``workers`` local processes."""

    address: str | None = None
    workers: int = 0


def check(text: str) -> Target:
    """``--cluster`` parsed, and Dask importable; else a one-line ConfigError."""
    target = parse(text)
    _distributed()
    return target


def parse(text: str) -> Target:
    """``local:N`` (N >= 1) or a scheduler address ``[PROTOCOL://]HOST:PORT``."""
    want = ("expected a scheduler address (tcp://HOST:PORT) or local:N (N worker processes "
            "on this machine)")
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f"--cluster: {want}, got {text!r}")
    text = text.strip()
    if text.startswith("local:"):
        n = text[len("local:"):]
        if not (n.isascii() and n.isdigit()) or int(n) < 1:   # not '²': ASCII digits only
            raise ConfigError(f"--cluster: local:N needs a whole number N >= 1, got {text!r}")
        return Target(workers=int(n))
    scheme, _, rest = text.rpartition("://")
    if scheme and scheme not in SCHEMES:
        raise ConfigError(f"--cluster: unknown protocol {scheme!r} in {text!r}; allowed: "
                          f"{', '.join(SCHEMES)}")
    host, _, port = rest.rpartition(":")
    if not host or not (port.isascii() and port.isdigit()) or not 0 < int(port) < 65536:
        raise ConfigError(f"--cluster: {want}, got {text!r}")
    if not _host(host):
        raise ConfigError(f"--cluster: {host!r} is not a host name or an IP address (an IPv6 "
                          f"address goes in brackets: tcp://[::1]:8786); {want}, got {text!r}")
    return Target(address=text)


def _host(host: str) -> bool:
    """A host name, an IPv4 address or a bracketed IPv6 address."""
    import ipaddress
    import re
    if host.startswith("[") or host.endswith("]"):
        try:
            return host.startswith("[") and host.endswith("]") and \
                ipaddress.ip_address(host[1:-1]).version == 6
        except ValueError:
            return False
    return bool(re.fullmatch(r"[A-Za-z0-9](?:[A-Za-z0-9._-]{0,252})", host)) and \
        host.isascii()


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ConfigError(INSTALL) from None
    return distributed


# ---- the client ----------------------------------------------------------------------
def local_cluster(workers: int):
    """A LocalCluster of ``workers`` processes (one thread each) on 127.0.0.1 only, with
    its dashboard on a free loopback port, and a scheduler that gives a chunk whose
    worker died :data:`LOCAL_ALLOWED_FAILURES` more tries and sends a worker no more
    queued tasks than it has threads."""
    import logging

    import dask
    distributed = _distributed()
    with dask.config.set({"distributed.scheduler.allowed-failures": LOCAL_ALLOWED_FAILURES,
                          "distributed.scheduler.worker-saturation": 1.0}):
        return distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            scheduler_port=0, dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL,
            preload=[__name__])


def dask_setup(worker) -> None:
    """Run by Dask in each worker process of :func:`local_cluster` as it starts (its
    ``preload``): Ctrl-C is left to the mjdob process, which shuts the cluster down (a
    terminal sends SIGINT to the whole process group, and every worker would print a
    traceback)."""
    import signal
    import threading
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def client_for(target: Target, log: Log | None = None) -> Iterator:
    """A connected ``distributed.Client``; the LocalCluster of ``local:N`` lives as long
    as the block, and both are closed on the way out, also on Ctrl-C."""
    distributed = _distributed()
    cluster = client = None
    quiet = _quiet_dask_logs()
    try:
        if target.address is None:
            cluster = local_cluster(target.workers)
            address = cluster.scheduler_address
        else:
            address = target.address
        try:
            client = distributed.Client(address, timeout=CONNECT_TIMEOUT,
                                        set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise ConfigError(f"--cluster: no Dask scheduler answered at {address} within "
                              f"{CONNECT_TIMEOUT:g} s ({type(err).__name__})") from None
        if log is not None:
            log(describe(client, target))
        yield client
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=CLOSE_TIMEOUT)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=CLOSE_TIMEOUT)
        quiet()


def _quiet_dask_logs() -> Callable[[], None]:
    """Dask's log lines in this process (its client, the scheduler of local:N) to
    CRITICAL only, until the returned function is called: mjdob says what it sees in its
    own lines, and a lost scheduler would otherwise print the client's tracebacks."""
    import logging
    handlers = [h for h in logging.getLogger("distributed").handlers
                if isinstance(h, logging.StreamHandler)]
    old = [h.level for h in handlers]
    for h in handlers:
        h.setLevel(logging.CRITICAL)

    def restore() -> None:
        for h, level in zip(handlers, old):
            h.setLevel(level)
    return restore


def describe(client, target: Target) -> str:
    """One line: scheduler, workers and threads, the dashboard's address if it has one."""
    info = client.scheduler_info()
    workers = info.get("workers", {})
    threads = sum(w.get("nthreads", 0) for w in workers.values())
    where = "started here" if target.address is None else "connected"
    text = (f"cluster ({where}): scheduler {client.scheduler.address}, {len(workers)} "
            f"worker(s), {threads} thread(s)")
    if "dashboard" in info.get("services", {}):
        text += f"; dashboard {client.dashboard_link}"
    return text if workers else text + "; waiting for workers"


# ---- running chunks ------------------------------------------------------------------
@dataclass
class _Piece:
    """Runs ``runs`` of chunk ``chunk`` (all of it, or a part after splits), with the
    task's arguments for exactly those runs; ``alone``: a single run that may be a poison
    run, run with nothing else of the sweep in flight."""

    chunk: int
    specs: list
    plans: list
    keep: object
    alone: bool = False

    @property
    def runs(self) -> list[int]:
        return [p.index for p in self.plans]

    def halves(self) -> list["_Piece"]:
        k = len(self.plans) // 2
        return [_Piece(self.chunk, self.specs[a:b], self.plans[a:b], self.keep, b - a == 1)
                for a, b in ((0, k), (k, len(self.plans)))]


def run_chunks(target: Target, chunks: list[list[int]], tasks: list[tuple], rows: Callable,
               log: Log | None = None) -> Iterator[tuple[list[int], list[dict]]]:
    """``(chunk, rows)`` as chunks finish on the cluster, ``rows(*task)`` computing them;
    a chunk split after worker deaths is yielded once all its runs have rows (in run
    order). See the module docstring for the faults."""
    with client_for(target, log) as client:
        yield from _Runner(client, rows, log).run(chunks, tasks)


class _Runner:
    def __init__(self, client, rows: Callable, log: Log | None):
        from distributed import KilledWorker, as_completed
        self.client, self.rows, self.log = client, rows, log
        self.killed = KilledWorker
        self.done = as_completed(loop=client.loop)
        self.flight: dict = {}           # future -> piece
        self.token = uuid.uuid4().hex[:12]
        self.submitted = 0               # submissions so far (task keys)
        self.env = environment()

    def run(self, chunks, tasks):
        queue = [_Piece(i, *task) for i, task in enumerate(tasks)]
        got: list[dict] = [{} for _ in chunks]
        try:
            self._fill(queue)
            while self.flight:
                future = next(self.done)
                piece = self.flight.pop(future)
                for row in self._outcome(future, piece, queue):
                    got[piece.chunk][row["run"]] = row
                if len(got[piece.chunk]) == len(chunks[piece.chunk]):
                    yield chunks[piece.chunk], [got[piece.chunk][i] for i in chunks[piece.chunk]]
                self._fill(queue)
        finally:
            self._cancel()

    def _fill(self, queue: list[_Piece]) -> None:
        """Submit queued pieces while fewer are in flight than the cluster has threads; a
        piece to run alone waits until nothing else is in flight, then runs by itself."""
        if not queue or any(p.alone for p in self.flight.values()):
            return
        if self.client.status != "running":
            self._lost()
        try:
            slots = max(1, sum(self.client.nthreads().values()))
        except Exception:  # noqa: BLE001  (the scheduler went away: the next future says so)
            slots = 1
        while queue and len(self.flight) < slots:
            if queue[0].alone and self.flight:
                return  # the workers drain, so that only a poison run can kill this one's
            piece = queue.pop(0)
            runs = piece.runs
            # a key of its own per submission: a chunk of one tried again alone must not
            # reuse the key of its erred future, which the client may still hold (Dask
            # would hand back that KilledWorker instead of running it)
            self.submitted += 1
            future = self.client.submit(task, self.rows, self.env, piece.specs, piece.plans,
                                        piece.keep, pure=False,
                                        key=f"mjdob-chunk-{runs[0]}-{runs[-1]}-{self.token}"
                                            f"-{self.submitted}")
            self.flight[future] = piece
            self.done.add(future)
            if piece.alone:
                return

    def _outcome(self, future, piece: _Piece, queue: list[_Piece]) -> list[dict]:
        """The rows of a finished piece; [] for a split one (its halves queued first)."""
        from concurrent.futures import CancelledError
        if future.status == "finished":
            try:
                return future.result()
            except (OSError, CancelledError):  # the rows could not be fetched: cut off
                self._lost()
        if future.status == "cancelled" or self.client.status != "running":
            self._lost()
        try:
            err = future.exception()
        except (OSError, CancelledError):
            self._lost()
        if not isinstance(err, self.killed):
            future.result()  # the task's own error, raised here as it would be serially
        runs = piece.runs
        if len(runs) == 1 and not piece.alone:  # a chunk of one: once more, by itself
            queue.insert(0, _Piece(piece.chunk, piece.specs, piece.plans, piece.keep, True))
            return []
        if len(runs) == 1:  # it alone was running when its workers died
            if self.log is not None:
                self.log(f"cluster: run {runs[0]} killed its worker every time: a failed row")
            return [dead_row(piece.plans[0], _tries(err))]
        if self.log is not None:
            self.log(f"cluster: runs {runs[0]}-{runs[-1]} killed their workers: split in two")
        queue[:0] = piece.halves()
        return []

    def _lost(self):
        raise SchedulerLost(
            "--cluster: lost the connection to the Dask scheduler at "
            f"{self.client.scheduler.address}; the finished runs are kept in --out: run "
            "the same command with --resume (on this or another scheduler) to continue")

    def _cancel(self) -> None:
        if self.flight and self.client.status == "running":
            with contextlib.suppress(Exception):
                self.client.cancel(list(self.flight), force=True)
        self.flight.clear()


def environment() -> dict[str, str]:
    """The versions that decide a run's bits: mjdob, Python, numpy, scipy, MuJoCo, numba."""
    import platform

    import numba

    from .results import versions
    return {**versions(), "python": platform.python_version(), "numba": numba.__version__}


def task(rows: Callable, env: dict[str, str], specs, plans, keep):
    """What a worker runs: ``rows(specs, plans, keep)``, after checking that the worker has
    the sweep's environment (``env``, the client's), since other versions give other bits."""
    here = environment()
    if here != env:
        diff = ", ".join(f"{k} {here.get(k)} (not {v})" for k, v in env.items()
                         if here.get(k) != v)
        raise ConfigError(f"--cluster: a worker's environment differs from this one: {diff}; "
                          "install the same environment on every worker (docs/CLUSTER.md)")
    return rows(specs, plans, keep)


def _tries(err) -> str:
    tries = getattr(err, "allowed_failures", None)
    last = getattr(getattr(err, "last_worker", None), "address", None)
    return (f"{tries + 1} tries" if tries is not None else "KilledWorker") + \
        (f", the last on {last}" if last else "")


def dead_row(plan, why: str) -> dict:
    """The row of a run whose worker process died every time it ran it (no metrics)."""
    from .sweep_rows import row
    failure = (f"the worker process died every time it ran this run ({why}); try it alone "
               "with 'mjdob run' and the run's overrides")
    return row(plan, SimpleNamespace(status="failed", failure=failure, metrics={},
                                     signals={}))


def max_deaths(allowed_failures: int, chunk: int) -> int:
    """Worker deaths one poison run can cause at most: every level of the bisection of a
    chunk of ``chunk`` runs tries ``allowed_failures + 1`` times (a chunk of one run is
    tried with others in flight, then alone: two levels too)."""
    return (allowed_failures + 1) * (1 + max(1, math.ceil(math.log2(max(1, chunk)))))
