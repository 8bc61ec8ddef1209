"""Exceptions with messages a user can act on."""


class ConfigError(ValueError):
    """A scenario, parameter or command-line value is invalid.

    The message names the field and the allowed values.
    """


class PlantFailure(RuntimeError):
    """The closed loop left the region where the run means anything (diverged, singular).

    Raised by plants, observers or controllers during a run; the simulation loop catches it,
    keeps what was recorded so far and marks the result as failed.
    """
