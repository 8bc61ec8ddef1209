"""The ``mjdob`` logger: library code logs its notes (``mjdob.sweep``, ``mjdob.cluster``,
``mjdob.period``, ...) and prints nothing itself; a library user captures them with
:mod:`logging` as usual (``logging.basicConfig(level=logging.INFO)``, or a handler on
``logging.getLogger("mjdob")``). Unconfigured, they go nowhere (a NullHandler, the
library convention).

The command line shows them on stderr as bare lines (:func:`cli_logging`): INFO and up by
default, DEBUG with ``-v``, WARNING and up with ``-q`` (or a command's ``--quiet``).
"""
from __future__ import annotations

import contextlib
import logging

logger = logging.getLogger("mjdob")
logger.addHandler(logging.NullHandler())

#: -q, default, -v
LEVELS = {-1: logging.WARNING, 0: logging.INFO, 1: logging.DEBUG}


def get(name: str) -> logging.Logger:
    """The logger ``mjdob.<name>``."""
    return logging.getLogger(f"mjdob.{name}")


class _Stderr(logging.Handler):
    """A record as its message alone, on the sys.stderr of the moment (a redirected or
    captured one too), above a live progress line."""

    def emit(self, record: logging.LogRecord) -> None:
        from .progress import write_line
        try:
            write_line(self.format(record))
        except Exception:  # noqa: BLE001  (logging must never raise into the caller)
            self.handleError(record)


@contextlib.contextmanager
def cli_logging(verbosity: int = 0):
    """Show the ``mjdob`` logger's records on stderr for the block, at the level of
    ``verbosity`` (-1, 0, 1); the logger is left as it was found."""
    handler = _Stderr()
    handler.setFormatter(logging.Formatter("%(message)s"))
    old_level, old_propagate = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(LEVELS[max(-1, min(1, verbosity))])
    logger.propagate = False     # the CLI's lines once, not again through a root handler
    try:
        yield logger
    finally:
        logger.removeHandler(handler)
        logger.setLevel(old_level)
        logger.propagate = old_propagate
