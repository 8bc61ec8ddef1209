"""Checks made before any simulation work: the memory a run will claim, and whether its
output can be written.

A run's memory is known before it starts: the kept rows times their columns, the per-tick
bookkeeping of the recorder, the seeded noise prepared for every physics step and the
disturbance block of one chunk. :func:`check_memory` refuses a run whose estimate is above
the limit — ``max_memory`` where the API takes it, else the environment variable
``MJDOB_MAX_MEMORY`` (``"16G"``, ``"512M"``, bytes), else :data:`DEFAULT_LIMIT` — with one
line naming the field that makes it large, instead of a ``MemoryError`` deep in numpy.
"""
from __future__ import annotations

import math
import os
import re
import tempfile
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .validation import show

#: refuse runs estimated above this many bytes unless the limit is raised
DEFAULT_LIMIT = 4 * 2**30
ENV = "MJDOB_MAX_MEMORY"
#: bytes of disturbance block per kernel chunk (mjdob.kernels.driver.CHUNK_BYTES)
_CHUNK = 32 * 2**20
_UNITS = {"": 1, "b": 1, "k": 2**10, "kb": 2**10, "kib": 2**10, "m": 2**20, "mb": 2**20,
          "mib": 2**20, "g": 2**30, "gb": 2**30, "gib": 2**30, "t": 2**40, "tb": 2**40,
          "tib": 2**40}
_SIZE = re.compile(r"^\s*([0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*$")


def parse_bytes(field: str, value: Any) -> int:
    """A memory size: a number of bytes, or text like ``"16G"``, ``"512 MiB"``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        number, unit = float(value), ""
    elif isinstance(value, str) and _SIZE.match(value):
        m = _SIZE.match(value)
        number, unit = float(m.group(1)), m.group(2).lower()
    else:
        raise ConfigError(f"{field}: expected a size such as 16G, 512M or a number of bytes, "
                          f"got {show(value)}")
    if unit not in _UNITS:
        raise ConfigError(f"{field}: unknown unit {unit!r} in {show(value)}; use K, M, G or T")
    size = number * _UNITS[unit]
    if not math.isfinite(size) or size <= 0:
        raise ConfigError(f"{field}: must be a size > 0, got {show(value)}")
    return int(size)


def memory_limit(max_memory: Any = None) -> int:
    """The limit in bytes: ``max_memory`` if given, else ``$MJDOB_MAX_MEMORY``, else the
    default (4 GiB)."""
    if max_memory is not None:
        return parse_bytes("max_memory", max_memory)
    env = os.environ.get(ENV)
    if env:
        return parse_bytes(ENV, env)
    return DEFAULT_LIMIT


def human(n: float) -> str:
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def estimate(scenario, columns: int, flags: int, d_columns: int,
             noise_columns: int) -> dict[str, float]:
    """Bytes a run of ``scenario`` claims, by cause.

    ``columns``: float columns of a recorded row (t included); ``flags``: uint8 columns
    (saturation); ``d_columns``: disturbance columns of one physics step; ``noise_columns``:
    columns of seeded disturbance noise (white and OU terms) prepared per physics step.
    """
    n_ticks = scenario.n_ticks + 1
    rows = math.ceil(n_ticks / scenario.record_every) + 1
    steps = round(scenario.horizon / scenario.dt_physics) + 2
    per_tick = 8.0 * scenario.substeps * max(d_columns, 1)
    return {
        # row of each tick, next kept row, and the index array they are made from
        "ticks": 24.0 * n_ticks,
        # the kept rows, and as much again for metrics and saving
        "rows": 2.0 * rows * (8 * columns + flags + 4),
        # white/OU noise: the draws, the filtered copy and the sum over terms
        "noise": 3.0 * 8 * steps * noise_columns,
        # the disturbance block of one chunk (at least one tick) and the noise block
        "block": 3.0 * max(per_tick, min(per_tick * n_ticks, _CHUNK)),
        # the sensor's and the actuator's delay lines (one row per delayed physics step)
        "delay": delay_bytes(scenario, columns, columns),
    }


def delay_bytes(scenario, outputs: int, inputs: int) -> float:
    """Bytes of the delay lines of ``scenario``'s sensor (``outputs`` channels) and
    actuator (``inputs`` channels)."""
    total = 0.0
    for spec, width in ((scenario.sensor, outputs), (scenario.actuator, inputs)):
        steps = max((d / scenario.dt_physics for d in spec.delay), default=0.0)
        if steps > 0:
            total += 8.0 * (steps + 2) * max(width, 1)
    return total


def check_delays(scenario, outputs: int, inputs: int, max_memory: Any = None) -> None:
    """Refuse delay lines above the memory limit before they are made."""
    limit = memory_limit(max_memory)
    need = delay_bytes(scenario, outputs, inputs)
    if need > limit:
        raise ConfigError(f"sensor.delay / actuator.delay: the delay lines would need about "
                          f"{human(need)} of memory, above the limit of {human(limit)}; "
                          f"shorten the delays or raise dt_physics, or raise the limit "
                          f"(--max-memory, or {ENV}=16G)")


_CAUSE = {
    "ticks": ("horizon", "{n:.3g} controller ticks (horizon / dt_control)",
              "shorten horizon or raise dt_control"),
    "rows": ("record_period", "{r:.3g} kept rows of {c} columns",
             "raise record_period or shorten horizon"),
    "noise": ("disturbances", "white/OU noise over {s:.3g} physics steps (horizon / dt_physics)",
              "shorten horizon or raise dt_physics"),
    "block": ("dt_physics", "{k:.3g} physics steps per controller tick "
                            "(dt_control / dt_physics)",
              "raise dt_physics or lower dt_control"),
    "delay": ("sensor.delay / actuator.delay", "the delay lines",
              "shorten the delays or raise dt_physics"),
}


def check_memory(scenario, columns: int, flags: int, d_columns: int, noise_columns: int,
                 max_memory: Any = None) -> float:
    """Refuse the run with a ConfigError if its estimate is above the limit; return the
    estimate in bytes."""
    limit = memory_limit(max_memory)
    parts = estimate(scenario, columns, flags, d_columns, noise_columns)
    total = sum(parts.values())
    if total <= limit:
        return total
    cause = max(parts, key=parts.get)
    field, what, fix = _CAUSE[cause]
    n_ticks = scenario.n_ticks + 1
    what = what.format(n=n_ticks, r=math.ceil(n_ticks / scenario.record_every) + 1,
                       c=columns, s=scenario.horizon / scenario.dt_physics,
                       k=scenario.substeps)
    raise ConfigError(f"{field}: the run would need about {human(total)} of memory, above "
                      f"the limit of {human(limit)} (mostly {what}); {fix}, or raise the "
                      f"limit (--max-memory, or {ENV}=16G)")


# ---- output ------------------------------------------------------------------------------
def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def _probe(field: str, folder: Path, target: Path) -> None:
    """Create and remove a file in ``folder`` (permissions, read-only file systems)."""
    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".mjdob-probe-"):
            pass
    except OSError as err:
        raise ConfigError(f"{field}: {target} cannot be written: no file can be made in "
                          f"{folder} ({err.strerror or err})") from None


def check_output_dir(field: str, path: str | Path, target: Path | None = None) -> Path:
    """``path`` is a folder that exists or can be made, and files can be written into it.
    Nothing is created."""
    path = Path(path)
    target = target or path
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{field}: {path} exists and is not a folder" if target == path
                          else f"{field}: {target} cannot be written: {path} is a file, "
                               "not a folder")
    base = _existing_ancestor(path)
    if not base.is_dir():
        raise ConfigError(f"{field}: {target} cannot be written: {base} is a file, not a "
                          "folder")
    _probe(field, base, target)
    return path


def check_output_file(field: str, path: str | Path) -> Path:
    """``path`` names a file that can be written (its folder exists or can be made)."""
    text = str(path)
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{field}: {path} is a folder; give a file name")
    if not text or text.endswith(("/", os.sep)):
        raise ConfigError(f"{field}: {show(text)} names a folder; give a file name")
    check_output_dir(field, path.parent, target=path)
    return path
