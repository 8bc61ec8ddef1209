"""A sweep folder's ``runs.csv`` as a pandas DataFrame with units (extra
``mjdob[notebook]``): checked against ``sweep.json`` (:func:`mjdob.sweep_files.read_sweep`),
metric columns without their ``[unit]`` suffix, the units in ``attrs``.
"""
from __future__ import annotations

from pathlib import Path

from .tables import _need


def read_sweep(folder):
    """See :func:`mjdob.read_sweep`."""
    pd = _need("pandas")
    from .sweep_files import read_sweep as checked
    meta, rows = checked(Path(folder))
    units, renamed = {}, {}
    for key in (rows[0] if rows else {}):
        if key.endswith("]") and " [" in key:
            base, unit = key[:-1].rsplit(" [", 1)
            renamed[key], units[base] = base, unit
    factor_units = _factor_units(meta)
    units.update({k: u for k, u in factor_units.items() if u})
    frame = pd.DataFrame(rows).rename(columns=renamed)
    if "run" in frame:
        frame = frame.set_index("run")
    frame.attrs = {"units": units, "sweep": meta, "folder": str(folder)}
    return frame


def _factor_units(meta: dict) -> dict[str, str]:
    """The grid and random factors' units, from the base scenario's field notes (those
    ``mjdob show`` writes as TOML comments); mismatch factors are relative."""
    spec = meta.get("spec", {})
    names = [*spec.get("grid", {}), *spec.get("random", {})]
    try:
        from .scenario import _notes   # the unit comments of `mjdob show`
        from .sweep import base_scenario, spec_from_dict
        notes = _notes(base_scenario(spec_from_dict(spec)))
    except Exception:  # noqa: BLE001 (units are a courtesy; the rows were checked)
        notes = {}
    out = {}
    for name in names:
        if name.startswith("mismatch."):
            out[name] = "1 (relative: true = nominal (1 + e))"
        elif name in notes:
            out[name] = notes[name].split(" = ")[0]
    return out
