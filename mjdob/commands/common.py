"""What the command modules share: loading a scenario, one run saved with its progress
line, the argparse types and arguments used by several commands, and one-line messages
on stderr."""
from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

from ..errors import ConfigError


def load_scenario(ref: str, overrides: list[str] | None = None):
    """A scenario by registry name or TOML path, with ``--set`` overrides applied."""
    from ..scenario import apply_overrides, load_toml
    from ..scenarios import get
    sc = load_toml(ref) if ref.endswith(".toml") else get(ref)
    return apply_overrides(sc, overrides or [])


def run_one(sc, out: Path, quiet: bool = False, max_memory=None):
    """Run ``sc`` (its ticks on a progress line unless ``quiet``) and save it in ``out``."""
    res = run_ticks(sc, quiet, max_memory)
    res.save(out)
    return res


def run_ticks(sc, quiet: bool = False, max_memory=None):
    """:func:`mjdob.run` with its controller ticks on a progress line unless ``quiet``."""
    from ..progress import bar
    from ..sim import run
    with bar(sc.name, unit="tick", enabled=not quiet) as ticks:
        return run(sc, progress=None if quiet else ticks, max_memory=max_memory)


#: the CLI's notes (on stderr through mjdob.log's handler; -q silences them)
log = logging.getLogger("mjdob.cli")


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
