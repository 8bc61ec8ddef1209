"""What the command modules share: loading a scenario, one run saved with its progress
line, the argparse types and arguments used by several commands, and one-line messages
on stderr."""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from ..errors import ConfigError


def load_scenario(ref: str, overrides: list[str] | None = None):
    """A scenario by registry name or TOML path, with ``--set`` overrides applied."""
    from ..scenario import apply_overrides, load_toml
    from ..scenarios import get
    sc = load_toml(ref) if ref.endswith(".toml") else get(ref)
    return apply_overrides(sc, overrides or [])


class ProgressLine:
    """A one-line progress report on stderr: percentage, elapsed and remaining time."""

    def __init__(self, label: str, stream=sys.stderr):
        self.label, self.stream, self.t0 = label, stream, time.perf_counter()
        self.tty = getattr(stream, "isatty", lambda: False)()
        self.last = -1.0

    def __call__(self, done: int, total: int) -> None:
        el = time.perf_counter() - self.t0
        # a terminal gets a live line twice a second; a log file a line every ~10 s
        if done < total and el - self.last < (0.5 if self.tty else 10.0):
            return
        self.last = el
        eta = el / done * (total - done) if done else 0.0
        end = "\n" if done >= total or not self.tty else ""
        self.stream.write(f"{chr(13) if self.tty else ''}{self.label}: {100 * done / total:5.1f}%  {el:6.1f} s elapsed, "
                          f"~{eta:5.1f} s left{end}")
        self.stream.flush()


def run_one(sc, out: Path, quiet: bool = False, max_memory=None):
    from ..sim import run
    res = run(sc, progress=None if quiet else ProgressLine(sc.name), max_memory=max_memory)
    res.save(out)
    return res


def note(text: str) -> None:
    """A line of its own on stderr, also under a live progress line (which redraws)."""
    tty = getattr(sys.stderr, "isatty", lambda: False)()
    error_line(f"\r\033[K{text}" if tty else text)


class NothingToShow(Exception):
    """A failed run recorded no row: exit 1 with one line."""


def number(low: float | None = None, strict: bool = True, name: str = "a number"):
    """An argparse type: a finite number (no nan/inf), > ``low`` (or >= with strict=False)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {name}, got {text!r}") from None
        if not math.isfinite(v) or (low is not None and (v <= low if strict else v < low)):
            raise argparse.ArgumentTypeError(f"expected {name}, got {text!r}")
        return v
    parse.__name__ = name
    return parse


def memory_size(text: str):
    from ..preflight import parse_bytes
    try:
        return parse_bytes("--max-memory", text)
    except ConfigError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("--max-memory: ")) from None


def error(message: str) -> None:
    from ..errors import one_line
    try:
        print(f"mjdob: error: {one_line(message)}", file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass   # stderr itself is gone


def error_line(text: str) -> None:
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass



def scenario_args(s) -> None:
    s.add_argument("scenario", help="scenario name (see 'mjdob list') or a .toml file")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set observer.poles=[-30,-35,-40]")


def memory_arg(s) -> None:
    s.add_argument("--max-memory", type=memory_size, metavar="SIZE",
                   help="refuse a run estimated to need more memory than this, e.g. 16G "
                        "(default: $MJDOB_MAX_MEMORY, else 4G)")
