"""Command line: mjdob list | show | run | reproduce | sweep | report | robust | check |
margin | identify | period | compare-observers | view, a thin layer over the library.

The commands are in :mod:`mjdob.commands`, a module per group, each with ``register(sub)``;
this module assembles the parser and handles every error. Every error is one line on
stderr, "mjdob: error: ...", and an exit code: 2 for bad input (a scenario, a value, a
path, a damaged result folder), 1 for a failed run or a file that could not be written,
130 for Ctrl-C, 143 for SIGTERM; a closed pipe ends quietly. No traceback reaches the user
(MJDOB_DEBUG=1 shows the traceback of an internal error).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import types
import warnings
from pathlib import Path

from .commands import analysis, check, common, reproduce, run, sweep, view
from .commands.common import NothingToShow as _NothingToShow
from .commands.common import error as _error
from .commands.common import error_line as _error_line
from .errors import ConfigError, ResultError
from .procpool import Processes as _Processes  # noqa: F401  (mjdob.cli._Processes)
from .procpool import check_jobs as _check_jobs  # noqa: F401
from .procpool import pool as _pool  # noqa: F401

DESCRIPTION = ("Disturbance observers and flatness-based control against MuJoCo/ODE plants "
               "(Kaldmae & Kotta 2020). Bad input gets one line and exit code 2, a failed "
               "run exit code 1, Ctrl-C 130.")

#: the command groups (mjdob.commands.*, each with ``register(sub)``), in the order of
#: 'mjdob --help'
COMMAND_GROUPS = (run, reproduce, sweep, check, analysis, view)

#: names that moved from this module to mjdob.commands, kept here: reading one gives the
#: command module's, and assigning one (a test's monkeypatch, a plug-in's hook) assigns it
#: where the commands look it up
_MOVED = {"run_one": common, "_REPRODUCE_HOOKS": reproduce,
          **{name: group for group in COMMAND_GROUPS for name in vars(group)
             if name.startswith("cmd_")}}
globals().update({name: getattr(owner, name) for name, owner in _MOVED.items()})


class _CliModule(types.ModuleType):
    """This module, with assignments to the moved names forwarded (see _MOVED)."""

    def __setattr__(self, name, value):
        if name in _MOVED:
            setattr(_MOVED[name], name, value)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _CliModule


class _Parser(argparse.ArgumentParser):
    """argparse with errors on one line: "mjdob: error: ... (see 'mjdob run --help')"."""

    def error(self, message):
        sys.stderr.write(f"mjdob: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    from .version import __version__
    p = _Parser(prog="mjdob", description=DESCRIPTION)
    p.add_argument("--version", action="version", version=f"mjdob {__version__}")
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="more messages (the 'mjdob' logger at DEBUG)")
    p.add_argument("-q", dest="less", action="count", default=0,
                   help="only warnings and errors: no progress, no notes (as a "
                        "command's --quiet)")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for group in COMMAND_GROUPS:
        group.register(sub)
    return p


class _Terminated(BaseException):
    """SIGTERM, raised where the process is, so that every cleanup runs on the way out."""


def _on_sigterm(signum, frame):
    raise _Terminated


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush does
    not report the pipe again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def _line_buffered(stream):
    """Make a text stream line-buffered (a pipe or file is block-buffered); returns the
    function that puts it back."""
    was = getattr(stream, "line_buffering", None)
    try:
        if was is False:
            stream.reconfigure(line_buffering=True)
    except (AttributeError, ValueError, OSError):
        return lambda: None
    return lambda: was is False and _reconfigure(stream, was)


def _reconfigure(stream, line_buffering: bool) -> None:
    try:
        stream.reconfigure(line_buffering=line_buffering)
    except (AttributeError, ValueError, OSError):
        pass


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:   # --help, --version, or a usage error (one line, code 2)
        return exit_.code if isinstance(exit_.code, int) else 0
    from .kernels import jitcache
    from .log import cli_logging
    verbosity = args.verbose - args.less - bool(getattr(args, "quiet", False))
    args.quiet = verbosity < 0   # -q is a command's --quiet (no progress either)
    notices = jitcache.compile_notices   # --quiet: no compile notice either, for this call
    jitcache.compile_notices = notices and verbosity >= 0
    lines = _line_buffered(sys.stdout)   # "wrote ..." lines reach a log as they are printed
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:   # not the main thread (an embedding program): leave signals alone
        pass
    try:
        with warnings.catch_warnings(), cli_logging(verbosity):
            warnings.showwarning = _show_warning
            # a library's deprecation is for its developers, not for a user of the CLI
            warnings.filterwarnings("ignore", category=DeprecationWarning)
            warnings.filterwarnings("ignore", category=PendingDeprecationWarning)
            return args.fn(args)
    except (ConfigError, ResultError) as err:
        _error(str(err))
        return 2
    except _NothingToShow as err:
        _error(str(err))
        return 1
    except KeyboardInterrupt:
        _error_line("mjdob: interrupted")
        return 130
    except _Terminated:
        _error_line("mjdob: terminated")
        return 143
    except BrokenPipeError:
        _quiet_stdout()   # the reader went away (e.g. 'mjdob list | head'): nothing to say
        return 141
    except OSError as err:
        where = f"{err.filename}: " if err.filename else ""
        _error(f"{where}{err.strerror or err}")
        return 1
    except Exception as err:  # the last line of defence: no traceback
        if os.environ.get("MJDOB_DEBUG"):
            raise
        _error(f"internal error: {type(err).__name__}: {err} (please report it; "
               "MJDOB_DEBUG=1 shows the traceback)")
        return 1
    finally:
        jitcache.compile_notices = notices
        lines()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning (numpy's overflow, a library's deprecation) on one line, like errors."""
    from .errors import one_line
    _error_line(f"mjdob: warning: {category.__name__}: {one_line(str(message))} "
                f"({Path(filename).name}:{lineno})")


if __name__ == "__main__":
    sys.exit(main())
