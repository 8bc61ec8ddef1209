"""Exceptions with messages a user can act on.

The messages of :class:`ConfigError` and :class:`ResultError` are one line: the command
line prints them as they are (``mjdob: error: ...``), so whitespace with line breaks in a
message is folded into single spaces here, once, for every raiser.
"""


def one_line(text: str) -> str:
    """``text`` with every line break (and the whitespace around it) folded to one space."""
    return " ".join(text.split()) if ("\n" in text or "\r" in text) else text


class _OneLine:
    def __init__(self, message: str = "", *args):
        super().__init__(one_line(str(message)), *args)


class ConfigError(_OneLine, ValueError):
    """A scenario, parameter or command-line value is invalid.

    The message names the field, what was given and the allowed values.
    """


class ResultError(_OneLine, ValueError):
    """A result folder is damaged, incomplete, inconsistent or not a result at all.

    Raised by :meth:`mjdob.results.Result.load`; the message names the folder and the file
    or array that is wrong.
    """


class PlantFailure(RuntimeError):
    """The closed loop left the region where the run means anything (diverged, singular).

    Raised by plants, observers or controllers during a run; the simulation loop catches it,
    keeps what was recorded so far and marks the result as failed.
    """
