"""Numbers as a person reads them in a view: plain digits rather than ``8.64e+04``, and a
readout in one SI prefix per signal with four significant digits of its own range, so that
a numerical zero reads 0 (not ``-9.797e-17 N``) and the digits do not jump frame to frame."""
from __future__ import annotations

import math

import numpy as np

#: units that take an SI prefix (others, e.g. degC, kg/h, um, keep theirs)
PREFIXED = ("N", "m", "s", "W", "V", "A", "Hz", "N m", "m/s", "rad", "rad/s")
_PREFIXES = ((1e9, "G"), (1e6, "M"), (1e3, "k"), (1.0, ""), (1e-3, "m"), (1e-6, "u"),
             (1e-9, "n"))
#: significant digits of a readout, counted from its largest magnitude
DIGITS = 4


def plain_number(x: float, digits: int = 3) -> str:
    """``x`` with ``digits`` significant digits, in plain notation from 1e-3 to 1e7
    (1440, 0.1, 86400, 12.3); outside that, scientific."""
    x = float(x)
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    if not 1e-3 <= abs(x) < 1e7:
        return f"{x:.{digits}g}"
    e = math.floor(math.log10(abs(x)))
    decimals = max(0, digits - 1 - e)
    text = f"{round(x, decimals - 0):.{decimals}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def prefix_for(peak: float, unit: str) -> tuple[float, str]:
    """(scale, prefixed unit) for values up to ``peak`` in ``unit``: the prefix that puts
    ``peak`` in [1, 1000); none for a unit that does not take one."""
    if unit not in PREFIXED or not (peak > 0 and math.isfinite(peak)):
        return 1.0, unit
    for scale, p in _PREFIXES:
        if peak >= scale:
            return scale, p + unit
    return _PREFIXES[-1][0], _PREFIXES[-1][1] + unit


def readout_texts(values, unit: str, digits: int = DIGITS) -> list[str]:
    """Each value as ``"<number> <unit>"``: one prefix and one number of decimals for the
    whole signal, from its largest finite magnitude (a value that rounds to zero is 0)."""
    v = np.asarray(values, dtype=float).ravel()
    finite = v[np.isfinite(v)]
    peak = float(np.max(np.abs(finite))) if finite.size else 0.0
    scale, shown = prefix_for(peak, unit)
    top = peak / scale
    decimals = max(0, digits - 1 - math.floor(math.log10(top))) if top > 0 else 0
    if scale == 1.0 and finite.size and np.all(finite == np.round(finite)):
        decimals = 0                            # counts (events so far) stay whole
    suffix = f" {shown}" if shown else ""
    out = []
    for x in v / scale:
        if not math.isfinite(x):
            out.append(f"{x}{suffix}")
            continue
        text = f"{x:.{decimals}f}"
        if float(text) == 0:
            text = f"{0:.{decimals}f}"          # no "-0.000"
        out.append(text + suffix)
    return out
