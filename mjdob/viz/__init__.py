"""Plots (matplotlib) and 3D views (meshcat, the optional extra ``mjdob[viz]``)."""
from __future__ import annotations

from ..errors import ConfigError

#: the install line named when meshcat is missing
INSTALL = "pip install 'mjdob[viz]'"


def meshcat_missing(what: str) -> str | None:
    """None if meshcat imports, else the one line that says ``what`` needs it and how to
    install it (a core install, e.g. a cluster worker's, has no meshcat and no IPython)."""
    try:
        import meshcat  # noqa: F401
    except ImportError:
        return f"{what} needs meshcat, an optional extra: {INSTALL}"
    return None


def require_meshcat(what: str) -> None:
    """A ConfigError naming the extra unless meshcat imports."""
    text = meshcat_missing(what)
    if text is not None:
        raise ConfigError(text)
